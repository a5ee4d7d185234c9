import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dockrl.errors import PipelineError
from dockrl.pipeline.refine.failure_regions import (
    Workspace,
    allocate,
    cell_of,
    failure_histogram,
    target_starts,
)

WS = Workspace(names=("x", "y", "yaw"), low=(0.0, -1.0, -0.5), high=(1.0, 1.0, 0.5))


def _cluster(rng, centre, n, spread=0.02):
    return np.asarray(centre) + rng.normal(0, spread, size=(n, 3))


def test_histogram_counts_every_failure_in_its_cell():
    rng = np.random.default_rng(1)
    failed = np.concatenate([_cluster(rng, (0.1, -0.8, 0.0), 7), _cluster(rng, (0.9, 0.8, 0.3), 2)])
    counts = failure_histogram(failed, WS, (4, 4, 2))
    assert counts.sum() == 9
    assert counts[0, 0, :].sum() == 7
    assert counts[3, 3, 1] == 2


def test_targeting_picks_the_densest_failure_cells():
    rng = np.random.default_rng(2)
    dense = _cluster(rng, (0.12, -0.85, -0.2), 12)
    medium = _cluster(rng, (0.6, 0.1, 0.2), 4)
    sparse = _cluster(rng, (0.9, 0.9, 0.4), 1)
    failed = np.concatenate([dense, medium, sparse])
    starts = target_starts(failed, 4, WS, (4, 4, 2), np.random.default_rng(0))
    assert starts.shape == (4, 3)
    cells = [tuple(c) for c in cell_of(starts, WS, (4, 4, 2))]
    dense_cell = tuple(cell_of(dense[:1], WS, (4, 4, 2))[0])
    medium_cell = tuple(cell_of(medium[:1], WS, (4, 4, 2))[0])
    sparse_cell = tuple(cell_of(sparse, WS, (4, 4, 2))[0])
    assert cells.count(dense_cell) == 3
    assert cells.count(medium_cell) == 1
    assert sparse_cell not in cells


def test_targeted_starts_stay_inside_their_cell_and_are_jittered():
    failed = np.tile([[0.3, 0.2, 0.1]], (5, 1))
    starts = target_starts(failed, 6, WS, (4, 4, 2), np.random.default_rng(3))
    assert (cell_of(starts, WS, (4, 4, 2)) == cell_of(failed[:1], WS, (4, 4, 2))).all()
    assert len(np.unique(starts[:, 0])) == 6  # jitter: no two identical


def test_targeting_is_seeded():
    failed = np.random.default_rng(4).random((20, 3)) * [1, 2, 1] - [0, 1, 0.5]
    a = target_starts(failed, 5, WS, (3, 3, 1), np.random.default_rng(9))
    b = target_starts(failed, 5, WS, (3, 3, 1), np.random.default_rng(9))
    c = target_starts(failed, 5, WS, (3, 3, 1), np.random.default_rng(10))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_no_failures_falls_back_to_uniform_starts():
    starts = target_starts(np.zeros((0, 3)), 5, WS, (2, 2, 2), np.random.default_rng(0))
    assert starts.shape == (5, 3)
    assert (starts >= np.array(WS.low)).all() and (starts <= np.array(WS.high)).all()


def test_allocate_sums_to_k_and_prefers_denser_cells_on_ties():
    counts = np.array([[3, 3], [0, 6]])
    plan = allocate(counts, 5)
    assert sum(plan.values()) == 5
    assert plan[(1, 1)] >= plan[(0, 0)] >= plan[(0, 1)]
    assert next(iter(plan)) == (1, 1)


def test_workspace_roundtrip_and_uniform_bounds():
    assert Workspace.from_dict(WS.to_dict()) == WS
    s = WS.sample_uniform(200, np.random.default_rng(0))
    assert s.min(axis=0).tolist() >= list(WS.low)
    assert (s.max(axis=0) <= np.array(WS.high)).all()


def test_bad_inputs_raise_one_line_errors():
    with pytest.raises(PipelineError, match=r"workspace: y: need finite low < high"):
        Workspace(("x", "y"), (0.0, 1.0), (1.0, 1.0))
    with pytest.raises(PipelineError, match=r"names/low/high: need equal"):
        Workspace(("x",), (0.0, 1.0), (1.0, 2.0))
    with pytest.raises(PipelineError, match=r"failed starts: shape: need \(n, 3\)"):
        failure_histogram(np.zeros((4, 2)), WS, (2, 2, 2))
    with pytest.raises(PipelineError, match=r"failed starts: values: need finite"):
        failure_histogram(np.full((1, 3), np.nan), WS, (2, 2, 2))
    with pytest.raises(PipelineError, match=r"failure grid: cells: need 3 positive"):
        failure_histogram(np.zeros((1, 3)), WS, (2, 0, 2))
    with pytest.raises(PipelineError, match=r"demos per iteration: need >= 0"):
        allocate(np.ones(3, dtype=np.int64), -1)
    with pytest.raises(PipelineError, match=r"workspace: .*need names, low, high"):
        Workspace.from_dict({"names": ["x"]})


@settings(max_examples=60, deadline=None)
@given(
    counts=st.lists(st.integers(0, 20), min_size=1, max_size=12),
    k=st.integers(0, 30),
)
def test_allocate_gives_exactly_k_to_failure_cells_roughly_proportionally(counts, k):
    arr = np.array(counts, dtype=np.int64)
    plan = allocate(arr, k)
    if arr.sum() == 0 or k == 0:
        assert plan == {}
        return
    assert sum(plan.values()) == k
    for (j,), n in plan.items():
        assert arr[j] > 0
        assert abs(n - arr[j] / arr.sum() * k) < 1.0 + 1e-9  # largest remainder: within one
    # a denser cell never gets fewer demonstrations than a sparser one
    got = [plan.get((j,), 0) for j in range(len(arr))]
    for a in range(len(arr)):
        for b in range(len(arr)):
            if arr[a] > arr[b]:
                assert got[a] >= got[b]

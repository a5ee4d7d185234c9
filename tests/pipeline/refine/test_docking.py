"""The docking simulator's stages of the refine loop: held-out starts, failed paths,
take-over recordings and pictures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dockrl.pipeline.refine.docking import DockingStages, _episode_path, takeover_picture
from dockrl.pipeline.refine.loop import Request
from dockrl.pipeline.refine.options import RefineOptions
from dockrl.pipeline.stages.discretize import discretize_dataset
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations

SCENARIO = RefineOptions(env="dock-forward").scenario


@pytest.fixture(scope="module")
def policy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("refine-sim")
    rep = record_demonstrations("dock-forward", root / "rec", TeleopOptions(n_episodes=2, seed=0))
    ingest(rep.files, rep.topic_map, root / "raw", IngestOptions(workers=0))
    base = discretize_dataset(root / "raw", root / "base", "dock-forward", coverage=False).output
    return DockingStages("dock-forward", SCENARIO, trials=30).train(Path(base), root / "policy", 0)


def test_given_held_out_poses_reproduce_the_sampled_evaluation(policy):
    sim = DockingStages("dock-forward", SCENARIO)
    first = sim.evaluate(policy, 12, 5, None)
    assert first.poses is not None and first.poses.shape == (12, 3)
    again = sim.evaluate(policy, 12, 5, first.poses)
    assert again.outcomes == first.outcomes and again.steps == first.steps
    assert np.allclose(again.starts, first.starts)
    assert sorted(first.paths) == first.failed() and first.failed()


def test_failed_paths_follow_their_episodes(policy):
    sim = DockingStages("dock-forward", SCENARIO)
    ev = sim.evaluate(policy, 12, 5, None)
    assert ev.paths  # the loop below runs (12 starts, 5 steps: some fail)
    for i, path in ev.paths.items():
        assert path.steps == ev.steps[i] and len(path.unlearnt) == len(path.lost) == path.steps + 1
        assert np.allclose(path.poses[0], ev.poses[i])


class _PlantedPolicy:
    """Q values fixed per state: equal (unlearnt) where the state's first value is 0."""

    def q_values(self, state):
        return np.array([1.0, 1.0, 1.0]) if state[0] == 0 else np.array([1.0, 2.0, 1.0])


class _Episode:
    def __init__(self) -> None:
        self.true_poses = [[0.0, 0.0, 0.0]] * 4
        self.actions = [0, 1, 2]
        self.perceived = [[0.0, 1.0, 2.0], [0.5, 1.0, 2.0], [None] * 3, [None, None, 1.0]]


def test_episode_path_flags_equal_action_values_and_unseen_markers():
    """Planted: unlearnt only where all three Q values are equal (row 0); lost only where
    all marker components are absent (row 2; row 3 sees one). A flag computed with
    ``any`` instead of ``all``, or ``lost`` from a single component, fails it."""
    path = _episode_path(_PlantedPolicy(), _Episode(), markers=3)
    assert path.unlearnt == (True, False, False, False)
    assert path.lost == (False, False, True, False)
    assert path.actions == (0, 1, 2) and np.isnan(path.perceived[2]).all()
    backward = _episode_path(_PlantedPolicy(), _Episode(), markers=2)
    assert backward.lost == (False, False, True, True)  # the head pan does not count


def test_collect_records_from_the_request_poses_with_provenance(tmp_path, policy):
    sim = DockingStages("dock-forward", SCENARIO)
    ev = sim.evaluate(policy, 12, 5, None)
    i = ev.failed()[0]
    path = ev.paths[i]
    t = max(0, path.steps - 3)
    prov = {"strategy": "takeover", "episode": i, "step": t, "pose": path.poses[t].tolist()}
    reqs = [Request(tuple(path.poses[t]), (0.0, 0.0, 0.0), prov)]
    got = sim.collect(reqs, tmp_path / "rec", 3)
    assert [idx for _, idx in got] == [0]
    report = json.loads((tmp_path / "rec" / "teleop_report.json").read_text())
    assert report["episodes"][0]["start"] == pytest.approx(path.poses[t].tolist())
    from mcap.reader import make_reader

    with got[0][0].open("rb") as fh:
        meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    assert json.loads(meta["dockrl.teleop"]["refine"]) == prov
    assert sim.collect([], tmp_path / "none", 3) == []


def test_takeover_picture_and_request_fields(tmp_path, policy):
    sim = DockingStages("dock-forward", SCENARIO)
    ev = sim.evaluate(policy, 12, 5, None)
    i = ev.failed()[0]
    path = ev.paths[i]
    png = takeover_picture("dock-forward", path, 2, tmp_path / "take.png")
    assert png.read_bytes()[:4] == b"\x89PNG"
    req = Request(
        tuple(path.poses[2]),
        (0.0, 0.0, 0.0),
        {"strategy": "takeover", "step": 2, "perceived_state": path.perceived[2].tolist()},
    )
    fields = sim.describe(req, path, tmp_path / "iteration-1-takeover-00")
    assert fields["picture"] == "iteration-1-takeover-00.png"
    assert list(fields["perceived_state"]) == ["d", "phi", "alpha"]
    assert sim.describe(req, None, tmp_path / "x") == {}

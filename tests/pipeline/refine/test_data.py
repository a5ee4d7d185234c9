import json
import math

import numpy as np
import pytest

from dockrl.datasets.hub.store import Hub
from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.sidecar import EpisodeProvenance
from dockrl.datasets.lerobot.writer import write_dataset
from dockrl.datasets.spec.discretizer import Discretizer
from dockrl.errors import HubError, PipelineError
from dockrl.evaluation.envs.docking.scenario import BACKWARD, FORWARD
from dockrl.pipeline.refine.data import (
    HubStore,
    merge_datasets,
    pose_to_start,
    poses_to_starts,
    start_to_pose,
    start_workspace,
    summarize_dataset,
)

DISC = Discretizer.integer_grid({"x": (0, 4), "y": (0, 4)})
FEATS = {
    "observation.state": Feature("float32", (2,), ["x", "y"]),
    "action": Feature("int64", (1,), ["a", "b"]),
    "observation.state_index": Feature("int64", (1,)),
}


def _dataset(root, cells, task="dock", source="a.mcap"):
    episodes = []
    for ep_cells in cells:
        states = np.asarray(ep_cells, dtype=np.float32)
        index = DISC.transform(states)[1].reshape(-1, 1)
        cols = {
            "observation.state": states,
            "action": np.zeros((len(states), 1), dtype=np.int64),
            "observation.state_index": index.astype(np.int64),
        }
        episodes.append((cols, task))
    meta = {
        "discretizer": DISC.to_dict(),
        "actions": ["a", "b"],
        "episodes": {str(i): {"source_file": f"{source}#{i}"} for i in range(len(cells))},
        "lineage": {"parent": "x"},
    }
    return write_dataset(root, episodes, fps=10, features=FEATS, metadata=meta)


def test_merge_appends_episodes_and_reindexes_provenance(tmp_path):
    base = _dataset(tmp_path / "base", [[[0, 0], [1, 0]], [[2, 2]]])
    add = _dataset(tmp_path / "add", [[[4, 4], [4, 3], [3, 3]]], task="new", source="b.mcap")
    prov = {"b.mcap#0": {"strategy": "takeover", "episode": 7, "step": 3, "pose": [0.1, 0, 3]}}
    out = merge_datasets(base, add, tmp_path / "merged", prov)
    r = DatasetReader(out)
    assert r.num_episodes == 3 and r.num_frames == 6
    assert r.episode(2).frames["observation.state"].tolist() == [[4, 4], [4, 3], [3, 3]]
    assert r.episode(2).task == "new" and r.episode(0).task == "dock"
    side = r.sidecar
    assert side.episodes[2] == EpisodeProvenance(
        source_file="b.mcap#0",
        source_episode=0,
        source_dataset=str(add),
        origin="refine",
        extra={"refine": prov["b.mcap#0"]},
    )  # the addition's episode 0, its recording kept, the refine loop's provenance
    assert side.episodes[0] == EpisodeProvenance(
        source_file="a.mcap#0", source_episode=0, source_dataset=str(base)
    )
    assert side.episodes[1].source_episode == 1 and side.episodes[1].origin == "recording"
    assert side.spec is not None and side.spec.discretizer == DISC
    assert side.lineage is None and "lineage" not in r.metadata  # a new dataset, no revision
    sources = side.runs["merge"]["sources"]
    assert r.metadata["version"] == 3 and [s["dataset"] for s in sources] == [str(base), str(add)]
    assert "refine" not in side.episodes[0].extra
    # without provenance for a recording: an empty refine entry
    bare = DatasetReader(merge_datasets(base, add, tmp_path / "bare")).sidecar
    assert bare.episodes[2].extra == {"refine": {}} and bare.episodes[2].origin == "refine"


def test_merge_stores_a_loop_written_recording_relative_to_the_refine_output(tmp_path):
    # the runner renames a stage's temporary directory into place afterwards, so a
    # recording the loop wrote itself is kept relative to the refine output directory
    base = _dataset(tmp_path / "base", [[[0, 0]]])
    add = _dataset(tmp_path / "add", [[[4, 4]]], source="/tmp/.tmp-refine/out/takeover/r.mcap")
    prov = {"r.mcap#0": {"strategy": "takeover", "recording": "takeover/iteration-1/r.mcap"}}
    side = DatasetReader(merge_datasets(base, add, tmp_path / "merged", prov)).sidecar
    assert side.episodes[1].source_file == "takeover/iteration-1/r.mcap"
    assert side.episodes[1].extra["refine"] == prov["r.mcap#0"]
    assert side.episodes[0].source_file == "a.mcap#0"  # the base's recordings untouched


def test_merge_rejects_different_features(tmp_path):
    base = _dataset(tmp_path / "base", [[[0, 0]]])
    other = write_dataset(
        tmp_path / "other",
        [({"observation.state": np.zeros((1, 3), np.float32)}, "t")],
        fps=10,
        features={"observation.state": Feature("float32", (3,), ["a", "b", "c"])},
    )
    with pytest.raises(PipelineError, match=r"other: features.action: does not match"):
        merge_datasets(base, other, tmp_path / "m")


def test_summary_counts_frames_and_coverage(tmp_path):
    ds = _dataset(tmp_path / "d", [[[0, 0], [1, 0], [1, 0]], [[2, 2]]])
    s = summarize_dataset(ds)
    assert (s.episodes, s.frames) == (2, 4)
    assert s.coverage == pytest.approx(3 / 25)
    plain = write_dataset(
        tmp_path / "plain",
        [({"observation.state": np.zeros((2, 2), np.float32)}, "t")],
        fps=10,
        features={"observation.state": FEATS["observation.state"]},
    )
    assert math.isnan(summarize_dataset(plain).coverage)


def test_hub_store_commits_arms_on_branches_with_tags_and_lineage(tmp_path):
    hub = Hub(tmp_path / "hub")
    base = _dataset(tmp_path / "base", [[[0, 0]]])
    store = HubStore(hub, "lab/dock")
    local, spec = store.base(base)
    assert spec.startswith("lab/dock@") and local == base
    assert store.base(base)[1] == spec  # unchanged content: same revision
    ds1 = _dataset(tmp_path / "it1", [[[0, 0]], [[1, 1]]])
    lineage = {"params": {"iteration": 1}, "inputs": [str(tmp_path / "r.mcap")]}
    t1 = store.commit(ds1, "takeover", "iteration-1", spec, lineage)
    c1 = store.commit(ds1, "random", "iteration-1", spec, lineage)
    rev = hub.resolve("lab/dock@takeover-iteration-1")
    assert t1 == f"lab/dock@{rev.short}"
    assert rev.stage == "refine" and rev.params == {"iteration": 1} and rev.inputs == ["r.mcap"]
    assert list(rev.parents) == [hub.resolve(spec).id]
    assert hub.resolve("lab/dock@random-iteration-1").short == c1.partition("@")[2]
    assert hub.branches("lab/dock")["refine-takeover"] == rev.id
    lineage_json = json.loads((hub.materialize(t1) / "meta" / "dockrl.json").read_text())
    assert lineage_json["lineage"]["stage"] == "refine"
    with pytest.raises(HubError, match=r"iteration-1: tag: already exists"):
        ds2 = _dataset(tmp_path / "it2", [[[3, 3]]])
        store.commit(ds2, "takeover", "iteration-1", t1, lineage)
    # a hub ref of another repo is copied into the refine repo
    other = HubStore(hub, "lab/copy")
    local2, spec2 = other.base(t1)
    assert spec2.startswith("lab/copy@") and DatasetReader(local2).num_episodes == 2


def test_a_new_run_on_a_repo_with_earlier_runs_claims_names_of_its_own(tmp_path):
    hub = Hub(tmp_path / "hub")
    base = _dataset(tmp_path / "base", [[[0, 0]]])
    first = HubStore(hub, "lab/dock", tag_prefix="x-")
    assert first.claim_prefix(("takeover", "random")) == "x-"  # an empty repo: as asked
    _, spec = first.base(base)
    ds1 = _dataset(tmp_path / "it1", [[[0, 0]], [[1, 1]]])
    first.commit(ds1, "takeover", "iteration-1", spec, {})
    second = HubStore(hub, "lab/dock", tag_prefix="x-")
    assert second.names_taken(("takeover", "random"), "x-") == [
        "branch x-refine-takeover",
        "tag x-takeover-iteration-1",
    ]
    assert second.claim_prefix(("takeover", "random")) == "x-run2-" == second.tag_prefix
    # the second run's commits, from the same base, go through (they failed before:
    # the branch head was no ancestor of the base, and the tag existed)
    second.commit(ds1, "takeover", "iteration-1", spec, {})
    assert hub.resolve("lab/dock@x-run2-takeover-iteration-1").parents == (hub.resolve(spec).id,)
    third = HubStore(hub, "lab/dock", tag_prefix="x-")
    assert third.claim_prefix(("takeover",)) == "x-run3-"
    assert HubStore(hub, "lab/dock").claim_prefix(("random",)) == ""  # other names are free


@pytest.mark.parametrize("scenario", [FORWARD, BACKWARD])
def test_start_parameters_roundtrip_and_workspace_covers_random_starts(scenario):
    ws = start_workspace(scenario)
    rng = np.random.default_rng(0)
    poses = np.array([scenario.sample_start(rng) for _ in range(50)])
    starts = poses_to_starts(scenario, poses)
    assert (starts >= np.array(ws.low) - 1e-9).all() and (starts <= np.array(ws.high) + 1e-9).all()
    back = np.array([start_to_pose(scenario, s) for s in starts])
    assert np.allclose(back[:, :2], poses[:, :2])
    assert np.allclose(np.cos(back[:, 2] - poses[:, 2]), 1.0)
    assert pose_to_start(scenario, back[0]) == pytest.approx(tuple(starts[0]))

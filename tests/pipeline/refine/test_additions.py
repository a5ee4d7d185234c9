"""refine/additions: demonstrations added to the base dataset, dataset summaries."""

import math

import numpy as np
import pytest

from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.sidecar import EpisodeProvenance
from dockrl.datasets.lerobot.writer import write_dataset
from dockrl.errors import PipelineError
from dockrl.pipeline.refine.additions import add_demonstrations, summarize_dataset
from tests.pipeline.refine.support import DISC, FEATS, small_dataset


def test_merge_appends_episodes_and_reindexes_provenance(tmp_path):
    base = small_dataset(tmp_path / "base", [[[0, 0], [1, 0]], [[2, 2]]])
    add = small_dataset(tmp_path / "add", [[[4, 4], [4, 3], [3, 3]]], task="new", source="b.mcap")
    prov = {"b.mcap#0": {"strategy": "takeover", "episode": 7, "step": 3, "pose": [0.1, 0, 3]}}
    out = add_demonstrations(base, add, tmp_path / "merged", prov)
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
    bare = DatasetReader(add_demonstrations(base, add, tmp_path / "bare")).sidecar
    assert bare.episodes[2].extra == {"refine": {}} and bare.episodes[2].origin == "refine"


def test_merge_stores_a_loop_written_recording_relative_to_the_refine_output(tmp_path):
    # the runner renames a stage's temporary directory into place afterwards, so a
    # recording the loop wrote itself is kept relative to the refine output directory
    base = small_dataset(tmp_path / "base", [[[0, 0]]])
    add = small_dataset(tmp_path / "add", [[[4, 4]]], source="/tmp/.tmp-refine/out/takeover/r.mcap")
    prov = {"r.mcap#0": {"strategy": "takeover", "recording": "takeover/iteration-1/r.mcap"}}
    side = DatasetReader(add_demonstrations(base, add, tmp_path / "merged", prov)).sidecar
    assert side.episodes[1].source_file == "takeover/iteration-1/r.mcap"
    assert side.episodes[1].extra["refine"] == prov["r.mcap#0"]
    assert side.episodes[0].source_file == "a.mcap#0"  # the base's recordings untouched


def test_merge_rejects_different_features(tmp_path):
    base = small_dataset(tmp_path / "base", [[[0, 0]]])
    other = write_dataset(
        tmp_path / "other",
        [({"observation.state": np.zeros((1, 3), np.float32)}, "t")],
        fps=10,
        features={"observation.state": Feature("float32", (3,), ["a", "b", "c"])},
    )
    with pytest.raises(PipelineError, match=r"other/meta/info\.json: features\.action: missing"):
        add_demonstrations(base, other, tmp_path / "m")


def test_summary_counts_frames_and_coverage(tmp_path):
    ds = small_dataset(tmp_path / "d", [[[0, 0], [1, 0], [1, 0]], [[2, 2]]])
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

"""Dataset diffs: files, episodes, frames, stats deltas, state coverage."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.hub.diff import Coverage, diff_datasets, episode_fingerprints, read_data
from dockrl.datasets.hub.store import Hub
from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.writer import write_dataset
from dockrl.errors import HubError, SpecError
from tests.datasets.hub.support import GRID_SPEC, make_dataset


def _write(root: Path, states_per_episode: list[list[int]], spec: dict[str, object]) -> Path:
    feats = {
        "observation.state": Feature("float32", (2,), ["x", "y"]),
        "action": Feature("int64", (1,)),
        "observation.state_index": Feature("int64", (1,)),
    }
    episodes = []
    for states in states_per_episode:
        s = np.asarray(states, dtype=np.int64)
        cols = {
            "observation.state": np.stack([s // 5, s % 5], axis=1).astype(np.float32),
            "action": np.zeros((len(s), 1), np.int64),
            "observation.state_index": s[:, None],
        }
        episodes.append((cols, "dock"))
    return write_dataset(
        root, episodes, fps=10, features=feats, metadata={"discretizer": spec}, use_videos=False
    )


def test_episodes_frames_and_coverage_from_writer_datasets(tmp_path: Path) -> None:
    a = _write(tmp_path / "a", [[0, 1, 2], [5, 6]], GRID_SPEC)
    b = _write(tmp_path / "b", [[0, 1, 2], [5, 7], [10, 11, 12, 13]], GRID_SPEC)
    d = diff_datasets(a, b, a_label="A", b_label="B")
    assert (d.a, d.b) == ("A", "B")
    assert d.episodes == (2, 3) and d.frames == (5, 9)
    assert d.episodes_added == [2] and d.episodes_removed == [] and d.episodes_changed == [1]
    assert d.coverage_a == Coverage(5, 25) and d.coverage_b == Coverage(9, 25)
    assert d.coverage_b is not None and d.coverage_b.fraction == pytest.approx(9 / 25)
    assert d.new_states == 5  # 7, 10, 11, 12, 13
    assert "data/chunk-000/file-000.parquet" in d.files_changed
    assert not d.identical
    counts = d.stats_delta["observation.state"]["count"]
    assert counts == [4.0]
    back = diff_datasets(b, a)
    assert back.episodes_removed == [2] and back.new_states == 1  # state 6


def test_identical_datasets_have_an_empty_diff(tmp_path: Path) -> None:
    a = make_dataset(tmp_path / "a")
    shutil.copytree(a, tmp_path / "b")
    d = diff_datasets(a, tmp_path / "b")
    assert d.identical and not d.episodes_changed and d.episodes == (2, 2)
    assert d.stats_delta["observation.state"] == {
        "mean": [0.0, 0.0],
        "max": [0.0, 0.0],
        "count": [0.0],
    }
    assert d.coverage_a is None and d.new_states is None


def test_stats_deltas_and_feature_changes(tmp_path: Path) -> None:
    a = make_dataset(tmp_path / "a", (3, 4))
    b = make_dataset(tmp_path / "b", (3, 4), offset=2.0)
    stats = json.loads((b / "meta" / "stats.json").read_text())
    stats["action"] = {"mean": [0.5]}
    stats["observation.state"]["max"] = [1.0, 2.0, 3.0]
    (b / "meta" / "stats.json").write_text(json.dumps(stats))
    d = diff_datasets(a, b)
    assert d.features_added == ["action"] and d.features_removed == []
    delta = d.stats_delta["observation.state"]
    assert delta["mean"] == pytest.approx([2.0, 4.0])
    assert delta["max"] is None  # shapes differ
    assert d.episodes_changed == [0, 1]  # every state moved
    assert json.loads(json.dumps(d.to_dict()))["episodes_changed"] == [0, 1]


def test_episode_fingerprint_ignores_global_index_and_row_order() -> None:
    import pyarrow as pa

    t1 = pa.table(
        {"episode_index": [0, 0, 1], "frame_index": [0, 1, 0], "index": [0, 1, 2], "x": [1, 2, 3]}
    )
    t2 = pa.table(
        {"episode_index": [1, 0, 0], "frame_index": [0, 1, 0], "index": [7, 9, 8], "x": [3, 2, 1]}
    )
    assert episode_fingerprints(t1) == episode_fingerprints(t2)
    t3 = t2.set_column(3, "x", pa.array([3, 2, 5]))
    assert episode_fingerprints(t3)[0] != episode_fingerprints(t1)[0]
    assert episode_fingerprints(t3)[1] == episode_fingerprints(t1)[1]
    with pytest.raises(HubError, match="where: episode_index: column missing"):
        episode_fingerprints(pa.table({"x": [1]}), "where")


def test_hub_diff_between_revisions_and_a_directory(tmp_path: Path) -> None:
    hub = Hub(tmp_path / "hub")
    a = hub.commit(
        "lab/g",
        make_dataset(tmp_path / "a", (2,), states=[0, 1], discretizer=GRID_SPEC),
        message="a",
    )
    b_dir = make_dataset(tmp_path / "b", (2, 3), states=[0, 1, 2, 3, 4], discretizer=GRID_SPEC)
    b = hub.commit("lab/g", b_dir, message="b")
    d = hub.diff("lab/g@" + a.short, "lab/g")
    assert (d.a, d.b) == (f"lab/g@{a.short}", f"lab/g@{b.short}")
    assert d.episodes_added == [1] and d.new_states == 3
    assert d.coverage_b == Coverage(5, 25)
    mixed = hub.diff(b.spec, b_dir)
    assert mixed.files_changed == ["meta/dockrl.json"]  # the hub added the lineage
    assert mixed.episodes_changed == []


def test_bad_inputs_raise_naming_the_file(tmp_path: Path) -> None:
    a = make_dataset(tmp_path / "a")
    b = make_dataset(tmp_path / "b", states=list(range(7)), discretizer={"variables": "nope"})
    with pytest.raises(SpecError, match=r"b/meta/dockrl.json: discretizer"):
        diff_datasets(a, b)
    (b / "meta" / "dockrl.json").write_text(json.dumps({"discretizer": [1]}))
    with pytest.raises(HubError, match=r"b/meta/dockrl.json: discretizer: expected an object"):
        diff_datasets(a, b)
    (a / "meta" / "stats.json").write_text("{broken")
    with pytest.raises(HubError, match=r"a/meta/stats.json: line 1: not valid JSON"):
        diff_datasets(a, b)
    (b / "data" / "chunk-000" / "file-000.parquet").write_bytes(b"not parquet")
    with pytest.raises(HubError, match=r"file-000.parquet: parquet: cannot read"):
        read_data(b)
    assert read_data(tmp_path) is None

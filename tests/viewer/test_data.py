"""dockrl.viewer.data: layout, episode records equal to the dataset, ingest, hub."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.hub.store import Hub
from dockrl.datasets.lerobot.info import load_info
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.errors import ViewerError
from dockrl.viewer.data import (
    dataset_layout,
    episode_record,
    hub_record,
    ingest_index,
    json_floats,
    select_episodes,
)
from tests.viewer.support import LABELS, rich_dataset


def _same(values: list[float | None], expected: np.ndarray) -> bool:
    exp = np.asarray(expected, dtype=np.float32).reshape(-1)
    got = np.array([math.nan if v is None else v for v in values], dtype=np.float64)
    return bool(np.array_equal(got.astype(np.float32), exp, equal_nan=True))


def test_layout_of_a_dockrl_dataset_and_of_a_lerobot_written_one(
    tmp_path: Path, fixtures_dir: Path
) -> None:
    root = rich_dataset(tmp_path / "ds")
    reader = DatasetReader(root)
    layout = dataset_layout(reader.info, reader.metadata)
    assert layout.state_names == ["size_left", "size_right", "head_pan"]
    assert layout.action_discrete and layout.action_labels == LABELS
    assert layout.reward_key == "next.reward" and layout.success_key == "next.success"
    assert layout.cameras == [("observation.images.head", "video")]
    lr = fixtures_dir / "lerobot-0.4.4-written"
    image = dataset_layout(load_info(lr / "image"), {})
    # lerobot's int64[1] action named ["action_index"] has no labels: integers are shown.
    assert image.action_discrete and image.action_labels is None
    assert image.cameras == [("observation.images.head", "image")]
    assert image.success_key is None


def test_episode_record_equals_the_dataset_nan_as_none(tmp_path: Path) -> None:
    root = rich_dataset(tmp_path / "ds")
    reader = DatasetReader(root)
    layout = dataset_layout(reader.info, reader.metadata)
    seen: list[tuple[str, Path]] = []
    for i in range(reader.num_episodes):
        rec = episode_record(
            reader,
            layout,
            i,
            video_source=lambda k, p: seen.append((k, p)) or p.name,
            image_sink=lambda *_: pytest.fail("no image features here"),
        )
        frames = reader.episode(i, decode_video=False).frames
        assert rec["length"] == len(frames["timestamp"])
        assert _same(rec["t"], frames["timestamp"])
        for j, name in enumerate(layout.state_names):
            assert _same(rec["state"][name], frames["observation.state"][:, j])
        assert rec["state"]["size_left"][1] is None
        assert rec["action"] == {"action": frames["action"][:, 0].tolist()}
        assert _same(rec["reward"], frames["next.reward"])
        assert rec["success"] is (i != 1)
        assert rec["augmented"] is (i == 2)
        assert rec["transform"] == ("mirror" if i == 2 else "identity")
        assert rec["origin"] == "recording"
        span = reader.episodes[i].videos["observation.images.head"]
        cam = rec["cameras"]["observation.images.head"]
        assert (cam["from"], cam["to"]) == (span["from_timestamp"], span["to_timestamp"])
    assert len({p for _, p in seen}) == 3  # one video file per episode


def test_image_frames_go_to_the_sink_as_the_stored_png_bytes(fixtures_dir: Path) -> None:
    reader = DatasetReader(fixtures_dir / "lerobot-0.4.4-written/image")
    layout = dataset_layout(reader.info, reader.metadata)
    got: dict[int, bytes] = {}

    def sink(key: str, k: int, data: bytes) -> str:
        got[k] = data
        return f"f{k}.png"

    rec = episode_record(reader, layout, 1, video_source=lambda *_: "", image_sink=sink)
    stored = reader.episode_table(1, ["observation.images.head"]).column(0).to_pylist()
    assert [got[k] for k in range(10)] == [s["bytes"] for s in stored]
    assert rec["cameras"]["observation.images.head"]["frames"][3] == "f3.png"
    assert rec["action"] == {"action": [4, 0, 0, 0, 4, 0, 0, 0, 4, 0]}


def test_ingest_report_beside_the_dataset_matched_by_exact_source_path(tmp_path: Path) -> None:
    root = rich_dataset(tmp_path / "ds")
    reader = DatasetReader(root)
    index = ingest_index(root, reader.metadata)
    assert index is not None
    assert index.entry(str(tmp_path / "rec_0.mcap"))["dropped"] == {"stale:/camera": 2}  # type: ignore[index]
    assert index.entry("elsewhere/rec_0.mcap") is None  # no guessing by file name
    assert ingest_index(tmp_path / "nothing", {}) is None
    (root.parent / "ds.ingest-report.json").write_text('{"files": 3}')
    with pytest.raises(ViewerError, match=r"ds.ingest-report.json: files: expected a list"):
        ingest_index(root, reader.metadata)


def test_json_floats_and_episode_lists() -> None:
    values = np.array([0.1, 1e-7, np.inf, 3.0], dtype=np.float32)
    out = json_floats(values)
    assert out[2] is None and np.float32(out[0]) == values[0] and np.float32(out[1]) == values[1]
    assert select_episodes(None, 3) == [0, 1, 2]
    assert select_episodes([2, 0, 2], 3) == [2, 0]
    with pytest.raises(ViewerError, match=r"^episodes: episode 5: out of range 0..2"):
        select_episodes([0, 5], 3)
    with pytest.raises(ViewerError, match=r"^episodes: episode -1: out of range"):
        select_episodes([-1], 3)
    with pytest.raises(ViewerError, match=r"^episodes: no episode selected"):
        select_episodes([], 3)


def test_hub_record_names_the_revision_and_its_history(tmp_path: Path) -> None:
    root = rich_dataset(tmp_path / "ds")
    hub = Hub(tmp_path / "hub")
    first = hub.commit("lab/view", root, message="ingest", stage="ingest")
    changed = tmp_path / "ds2"
    shutil.copytree(root, changed)
    (changed / "meta/extra.txt").write_text("x")
    second = hub.commit("lab/view", changed, message="discretize", stage="discretize")
    rec = hub_record(hub, "lab/view")
    assert rec["id"] == second.id and rec["parents"] == [first.id]
    assert [h["short"] for h in rec["history"]] == [second.short, first.short]
    assert [h["message"] for h in rec["history"]] == ["discretize", "ingest"]


def test_a_layout_3_dataset_shows_the_label_and_absent_values_as_gaps(tmp_path: Path) -> None:
    from dockrl.datasets.lerobot.info import Feature
    from dockrl.datasets.lerobot.writer import write_dataset

    feats = {
        "observation.state": Feature("float32", (2,), ["d", "phi"]),
        "observation.state_present": Feature("float32", (2,), ["d", "phi"]),
        "action": Feature("float32", (1,), ["forward"]),
        "action_index": Feature("int64", (1,), ["F", "B"]),
    }
    columns = {
        "observation.state": np.array([[30.0, 1.0], [0.0, 0.0], [28.0, 0.5]], np.float32),
        "observation.state_present": np.array([[1, 1], [0, 0], [1, 1]], np.float32),
        "action": np.array([[1.0], [-1.0], [1.0]], np.float32),
        "action_index": np.array([[0], [1], [0]], np.int64),
    }
    root = write_dataset(tmp_path / "ds", [(columns, "dock")], fps=2, features=feats)
    reader = DatasetReader(root)
    layout = dataset_layout(reader.info, reader.metadata)
    assert layout.action_key == "action_index" and layout.action_labels == ["F", "B"]
    rec = episode_record(
        reader, layout, 0, video_source=lambda k, p: p.name, image_sink=lambda *_: None
    )
    assert rec["action"] == {"action_index": [0, 1, 0]}
    assert rec["state"] == {"d": [30.0, None, 28.0], "phi": [1.0, None, 0.5]}

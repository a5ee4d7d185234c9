"""dockrl.viewer.page: the written page's data equals the dataset, its files exist."""

from __future__ import annotations

import filecmp
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.hub.store import Hub
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.tables import decode_png
from dockrl.errors import DatasetError, ViewerError
from dockrl.viewer.page import write_viewer
from tests.viewer.support import embedded, referenced_files, rich_dataset


@pytest.fixture(autouse=True)
def _no_video_decoding(monkeypatch: pytest.MonkeyPatch) -> None:
    """The viewer never decodes a video (memory stays flat in dataset size)."""

    def refuse(*_a: object, **_k: object) -> None:
        pytest.fail("the viewer decoded a video")

    monkeypatch.setattr("dockrl.datasets.lerobot.reader.decode_frames", refuse)


def _floats(values: list[float | None]) -> np.ndarray:
    return np.array([math.nan if v is None else v for v in values]).astype(np.float32)


def test_embedded_data_parsed_back_equals_the_dataset(tmp_path: Path) -> None:
    root = rich_dataset(tmp_path / "ds")
    result = write_viewer(root, tmp_path / "view")
    blocks = embedded(result.index_html)
    reader = DatasetReader(root)
    ds = blocks["dockrl-dataset"]
    assert ds["total_episodes"] == 3 and ds["fps"] == 4
    assert [e["index"] for e in ds["episodes"]] == [0, 1, 2]
    assert [e["success"] for e in ds["episodes"]] == [True, False, True]
    assert [e["dropped"] for e in ds["episodes"]] == [2, 0, 0]
    assert ds["layout"]["action"]["labels"] == ["F", "B", "L", "R", "TL", "TR"]
    for i in range(3):
        rec = blocks[f"dockrl-episode-{i}"]
        frames = reader.episode(i, decode_video=False).frames
        state = np.stack([_floats(rec["state"][n]) for n in ds["layout"]["state"]["names"]], 1)
        np.testing.assert_array_equal(state, frames["observation.state"])
        np.testing.assert_array_equal(_floats(rec["t"]), frames["timestamp"][:, 0])
        assert rec["action"]["action"] == frames["action"][:, 0].tolist()
        np.testing.assert_array_equal(_floats(rec["reward"]), frames["next.reward"][:, 0])
    assert blocks["dockrl-episode-0"]["ingest"]["sync_age_s"]["/camera"] == {
        "p50": 0.01,
        "p95": 0.04,
    }
    assert blocks["dockrl-episode-2"]["ingest"] is None  # its recording is not in the report
    files = referenced_files(result.index_html, blocks)
    assert len(files) == 3 and all(f.is_file() for f in files)
    assert all(root.resolve() in f.parents for f in files)  # referenced, not copied
    html = result.index_html.read_text()
    assert not re.search(r"""(src|href)=["']?(https?:)?//""", html)  # nothing from the network


def test_copy_videos_and_an_episode_subset(tmp_path: Path) -> None:
    root = rich_dataset(tmp_path / "ds")
    result = write_viewer(root, tmp_path / "view", episodes=[2, 0], copy_videos=True)
    blocks = embedded(result.index_html)
    assert sorted(k for k in blocks if k.startswith("dockrl-episode-")) == [
        "dockrl-episode-0",
        "dockrl-episode-2",
    ]
    files = referenced_files(result.index_html, blocks)
    assert len(result.copied_videos) == 2
    assert all((tmp_path / "view").resolve() in f.parents and f.is_file() for f in files)
    reader = DatasetReader(root)
    original = root / reader.info.video_file("observation.images.head", 0, 2)
    copied = tmp_path / "view/videos/observation.images.head/chunk-000/file-002.mp4"
    assert filecmp.cmp(original, copied, shallow=False)


def test_image_mode_lerobot_fixture_frames_written_as_stored(
    tmp_path: Path, fixtures_dir: Path
) -> None:
    root = fixtures_dir / "lerobot-0.4.4-written/image"
    result = write_viewer(root, tmp_path / "view")
    assert result.image_frames == 30
    blocks = embedded(result.index_html)
    reader = DatasetReader(root)
    for i in range(3):
        frames = reader.episode(i).frames["observation.images.head"]
        paths = [
            f
            for f in referenced_files(
                result.index_html, {"dockrl-episode-x": blocks[f"dockrl-episode-{i}"]}
            )
        ]
        assert len(paths) == len(frames)
        for k in (0, len(frames) - 1):
            np.testing.assert_array_equal(decode_png(paths[k].read_bytes(), "t"), frames[k])


def test_lerobot_video_fixture_and_rewrite_of_an_existing_viewer(
    tmp_path: Path, fixtures_dir: Path
) -> None:
    root = fixtures_dir / "lerobot-0.4.4-written/video"
    out = tmp_path / "view"
    write_viewer(root, out, copy_videos=True)
    assert (out / "videos").is_dir()
    result = write_viewer(root, out)  # a viewer may be rewritten; stale copies go
    assert not (out / "videos").exists()
    blocks = embedded(result.index_html)
    spans = [blocks[f"dockrl-episode-{i}"]["cameras"]["observation.images.head"] for i in range(3)]
    assert [(s["from"], s["to"]) for s in spans] == [(0.0, 4.0), (4.0, 9.0), (9.0, 15.0)]
    assert all(f.is_file() for f in referenced_files(result.index_html, blocks))


def test_refuses_a_foreign_directory_and_bad_input(tmp_path: Path) -> None:
    root = rich_dataset(tmp_path / "ds")
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    with pytest.raises(ViewerError, match=r"mine: out: not empty and not a dockrl viewer"):
        write_viewer(root, foreign)
    assert (foreign / "notes.txt").read_text() == "keep me"
    with pytest.raises(ViewerError, match=r"^episodes: episode 3: out of range 0..2"):
        write_viewer(root, tmp_path / "v", episodes=[3])
    with pytest.raises(DatasetError, match=r"not a hub reference"):
        write_viewer(tmp_path / "missing", tmp_path / "v")


def test_a_hub_reference_shows_revision_and_copies_the_videos(tmp_path: Path) -> None:
    root = rich_dataset(tmp_path / "ds")
    hub = Hub(tmp_path / "hub")
    rev = hub.commit("lab/view", root, message="first", stage="ingest")
    result = write_viewer("lab/view@main", tmp_path / "view", hub=hub)
    blocks = embedded(result.index_html)
    assert blocks["dockrl-dataset"]["hub"]["id"] == rev.id
    assert blocks["dockrl-dataset"]["name"] == f"lab/view@main (lab/view@{rev.id[:12]})"
    files = referenced_files(result.index_html, blocks)
    assert len(result.copied_videos) == 3
    assert all((tmp_path / "view").resolve() in f.parents for f in files)
    shutil.rmtree(tmp_path / "hub")  # the page no longer needs the hub
    assert all(f.is_file() for f in files)


def test_a_hub_checkout_shows_its_stored_lineage_and_refine_origin(tmp_path: Path) -> None:
    root = rich_dataset(tmp_path / "ds")
    hub = Hub(tmp_path / "hub")
    rev = hub.commit("lab/view", root, message="first", stage="ingest")
    checkout = hub.checkout("lab/view", tmp_path / "co")
    result = write_viewer(checkout, tmp_path / "view")
    ds = embedded(result.index_html)["dockrl-dataset"]
    assert ds["hub"] is None  # a directory, not a ref
    assert ds["lineage"]["message"] == "first" and ds["lineage"]["repo"] == rev.repo
    assert [e["origin"] for e in ds["episodes"]] == ["recording"] * 3

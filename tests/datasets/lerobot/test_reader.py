"""DatasetReader: lerobot-written fixtures, version and consistency errors."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.errors import DatasetConsistencyError, DatasetError, DatasetVersionError, VideoError
from tests.datasets.format_support import fixture_image, write_fixture_like

LEROBOT = Path(__file__).resolve().parents[2] / "fixtures" / "lerobot-0.4.4-written"


@pytest.mark.parametrize("mode", ["video", "image"])
def test_reads_lerobot_written_fixture(mode: str) -> None:
    reader = DatasetReader(LEROBOT / mode)
    assert reader.num_episodes == 3 and reader.num_frames == 30
    assert reader.tasks == ["dock forward", "dock forward from the left"]
    assert [e.length for e in reader.episodes] == [8, 10, 12]
    assert [e.tasks for e in reader.episodes][2] == ["dock forward from the left"]
    assert reader.metadata == {}
    for i, n in enumerate((8, 10, 12)):
        ep = reader.episode(i)
        k = np.arange(n)
        assert ep.index == i and ep.length == n
        np.testing.assert_allclose(ep.frames["observation.state"][:, 0], 40 - 2.5 * k)
        assert ep.frames["observation.state"].shape == (n, 3)
        assert ep.frames["action"].shape == (n, 1) and ep.frames["action"].dtype == np.int64
        np.testing.assert_array_equal(ep.frames["action"][:, 0], np.where(k % 4 == 0, 4, 0))
        assert ep.frames["next.done"].dtype == np.bool_
        assert ep.frames["next.done"][:, 0].tolist() == [False] * (n - 1) + [True]
        np.testing.assert_allclose(ep.frames["timestamp"][:, 0], k / 2)
        images = ep.frames["observation.images.head"]
        assert images.shape == (n, 48, 64, 3) and images.dtype == np.uint8
        expected = np.stack([fixture_image(j) for j in k])
        err = np.abs(images.astype(float) - expected).mean()
        assert err == 0.0 if mode == "image" else err < 4.0
    assert ep.task == "dock forward from the left"


def test_episode_without_video_decoding_and_table() -> None:
    reader = DatasetReader(LEROBOT / "video")
    ep = reader.episode(0, decode_video=False)
    assert "observation.images.head" not in ep.frames
    table = reader.table(["index", "action"])
    assert table.column_names == ["index", "action"] and table.num_rows == 30
    assert len(list(reader.iter_episodes(decode_video=False))) == 3
    assert set(reader.stats["observation.state"]) >= {"mean", "q99"}
    with pytest.raises(DatasetError, match=r"episode 3: out of range 0\.\.2"):
        reader.episode(3)


def _copy(tmp_path: Path, mode: str = "video") -> Path:
    root = tmp_path / "ds"
    shutil.copytree(LEROBOT / mode, root)
    return root


def _edit_info(root: Path, **changes: object) -> None:
    raw = json.loads((root / "meta/info.json").read_text())
    raw.update(changes)
    (root / "meta/info.json").write_text(json.dumps(raw))


def test_version_errors_name_the_file(tmp_path: Path) -> None:
    root = _copy(tmp_path)
    _edit_info(root, codebase_version="v2.0")
    with pytest.raises(DatasetVersionError, match=r"ds/meta/info\.json: codebase_version: 'v2\.0'"):
        DatasetReader(root)
    _edit_info(root, codebase_version=None)
    with pytest.raises(DatasetVersionError, match=r"codebase_version: None is not 'v3\.0'"):
        DatasetReader(root)


@pytest.mark.parametrize(
    ("change", "pattern"),
    [
        ({"total_frames": 31}, r"info\.json: total_frames: 31 but the episodes sum to 30"),
        ({"total_episodes": 4}, r"info\.json: total_episodes: 4 but meta/episodes lists 3"),
        ({"total_tasks": 1}, r"info\.json: total_tasks: 1 but meta/tasks\.parquet has 2"),
    ],
)
def test_totals_must_agree(tmp_path: Path, change: dict[str, int], pattern: str) -> None:
    root = _copy(tmp_path)
    _edit_info(root, **change)
    with pytest.raises(DatasetConsistencyError, match=pattern):
        DatasetReader(root)


def test_parquet_rows_must_agree_with_totals(tmp_path: Path) -> None:
    root = _copy(tmp_path, "image")
    path = root / "data/chunk-000/file-000.parquet"
    pq.write_table(pq.read_table(path).slice(0, 29), path)
    with pytest.raises(
        DatasetConsistencyError, match=r"total_frames: 30 but the data parquet files have 29 rows"
    ):
        DatasetReader(root)


def test_missing_and_corrupt_files_name_the_file(tmp_path: Path) -> None:
    root = _copy(tmp_path)
    (root / "videos/observation.images.head/chunk-000/file-000.mp4").unlink()
    with pytest.raises(DatasetConsistencyError, match=r"file-000\.mp4: video file of episode 0"):
        DatasetReader(root)
    root = _copy(tmp_path / "b")
    (root / "data/chunk-000/file-000.parquet").unlink()
    with pytest.raises(
        DatasetConsistencyError, match=r"data/chunk-000/file-000\.parquet: data file not found"
    ):
        DatasetReader(root)
    root = _copy(tmp_path / "c")
    (root / "data/chunk-000/file-000.parquet").write_bytes(b"garbage")
    with pytest.raises(DatasetError, match=r"file-000\.parquet: not a readable parquet file"):
        DatasetReader(root)
    root = _copy(tmp_path / "d")
    (root / "meta/tasks.parquet").unlink()
    with pytest.raises(DatasetError, match=r"meta/tasks\.parquet: file not found"):
        DatasetReader(root)
    root = _copy(tmp_path / "e")
    shutil.rmtree(root / "meta/episodes")
    with pytest.raises(DatasetError, match=r"meta/episodes: no episodes parquet files"):
        DatasetReader(root)
    with pytest.raises(DatasetError, match=r"nothing: not a directory"):
        DatasetReader(tmp_path / "nothing")


def test_truncated_video_is_a_video_error(tmp_path: Path) -> None:
    root = _copy(tmp_path)
    mp4 = root / "videos/observation.images.head/chunk-000/file-000.mp4"
    mp4.write_bytes(mp4.read_bytes()[:200])
    reader = DatasetReader(root)
    with pytest.raises(VideoError, match=r"file-000\.mp4: "):
        reader.episode(2)


def test_episode_index_gaps_are_inconsistent(tmp_path: Path) -> None:
    root = _copy(tmp_path, "image")
    path = root / "meta/episodes/chunk-000/file-000.parquet"
    table = pq.read_table(path)
    idx = table.schema.get_field_index("dataset_from_index")
    table = table.set_column(idx, "dataset_from_index", [[0, 9, 18]])
    pq.write_table(table, path)
    with pytest.raises(
        DatasetConsistencyError, match=r"episode 1: dataset_from_index/dataset_to_index \[9, 18\)"
    ):
        DatasetReader(root)


def test_dockrl_metadata_sidecar_errors(tmp_path: Path) -> None:
    root = write_fixture_like(tmp_path / "ds", visual="image", lengths=(2,))
    (root / "meta/dockrl.json").write_text("[1, 2]")
    with pytest.raises(DatasetError, match=r"dockrl\.json: top level: expected a JSON object, got"):
        _ = DatasetReader(root).metadata
    (root / "meta/dockrl.json").write_text("{")
    with pytest.raises(DatasetError, match=r"dockrl\.json: line 1: not valid JSON"):
        _ = DatasetReader(root).metadata

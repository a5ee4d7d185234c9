"""meta/info.json dataclasses: round trip against lerobot's files, validation errors."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from dockrl.datasets.lerobot.info import (
    CODEBASE_VERSION,
    DatasetInfo,
    Feature,
    default_features,
    load_info,
    write_info,
)
from dockrl.errors import DatasetError, DatasetVersionError, FeatureError

LEROBOT = Path(__file__).resolve().parents[2] / "fixtures" / "lerobot-0.4.4-written"


@pytest.mark.parametrize("mode", ["video", "image"])
def test_round_trip_equals_lerobot_info_field_by_field(mode: str, tmp_path: Path) -> None:
    raw = json.loads((LEROBOT / mode / "meta/info.json").read_text())
    info = load_info(LEROBOT / mode)
    assert info.codebase_version == CODEBASE_VERSION
    assert (info.fps, info.total_episodes, info.total_frames, info.total_tasks) == (2, 3, 30, 2)
    assert info.video_keys == (["observation.images.head"] if mode == "video" else [])
    out = info.to_dict()
    for key, value in raw.items():
        assert out[key] == value, key
    assert list(out) == list(raw)
    write_info(info, tmp_path)
    assert json.loads((tmp_path / "meta/info.json").read_text()) == raw


def test_video_feature_info_block_is_kept() -> None:
    info = load_info(LEROBOT / "video")
    block = info.features["observation.images.head"].info
    assert block is not None
    assert block["video.codec"] == "av1"
    assert block["video.pix_fmt"] == "yuv420p"
    assert block["has_audio"] is False


def test_paths_are_formatted_like_lerobot() -> None:
    info = load_info(LEROBOT / "video")
    assert info.data_file(1, 12) == "data/chunk-001/file-012.parquet"
    assert info.video_file("cam", 0, 2) == "videos/cam/chunk-000/file-002.mp4"


def test_defaults_and_shapes() -> None:
    assert all(f.shape == (1,) for f in default_features().values())
    assert default_features()["timestamp"].dtype == "float32"
    assert Feature("float32", [2], ["x", "y"]).shape == (2,)


def _copy_with(tmp_path: Path, **changes: object) -> Path:
    root = tmp_path / "ds"
    shutil.copytree(LEROBOT / "image", root)
    raw = json.loads((root / "meta/info.json").read_text())
    raw.update(changes)
    (root / "meta/info.json").write_text(json.dumps(raw))
    return root


def test_v2_dataset_gets_a_version_error_naming_the_file(tmp_path: Path) -> None:
    root = _copy_with(tmp_path, codebase_version="v2.1")
    with pytest.raises(
        DatasetVersionError, match=r"info\.json: codebase_version: 'v2.1'.*v3\.0.*convert"
    ):
        load_info(root)


def test_unknown_version_gets_a_version_error(tmp_path: Path) -> None:
    with pytest.raises(DatasetVersionError, match=r"codebase_version: 'v4\.0' is not 'v3\.0'$"):
        load_info(_copy_with(tmp_path, codebase_version="v4.0"))


def test_missing_and_invalid_info(tmp_path: Path) -> None:
    with pytest.raises(
        DatasetError, match=r"meta/info\.json: no such info file \(is .* a LeRobot dataset\?\)"
    ):
        load_info(tmp_path)
    (tmp_path / "meta").mkdir()
    (tmp_path / "meta/info.json").write_text("{not json")
    with pytest.raises(DatasetError, match=r"info\.json: line 1: not valid JSON"):
        load_info(tmp_path)


def test_bad_fields_name_the_field(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match=r"info\.json: fps: expected an integer"):
        load_info(_copy_with(tmp_path / "a", fps="fast"))
    assert load_info(_copy_with(tmp_path / "f", fps=2.0)).fps == 2
    with pytest.raises(DatasetError, match=r"info\.json: fps: must be positive"):
        load_info(_copy_with(tmp_path / "b", fps=0))
    with pytest.raises(DatasetError, match=r"info\.json: features: expected a non-empty object"):
        load_info(_copy_with(tmp_path / "c", features={}))
    bad = {"x": {"dtype": "complex", "shape": [1]}}
    with pytest.raises(FeatureError, match=r"info\.json: features\.x\.dtype: 'complex'"):
        load_info(_copy_with(tmp_path / "d", features=bad))
    bad = {"x": {"dtype": "float32"}}
    with pytest.raises(FeatureError, match=r"features\.x: missing key 'shape'"):
        load_info(_copy_with(tmp_path / "e", features=bad))


def test_feature_validation() -> None:
    with pytest.raises(FeatureError, match=r"shape: video features need shape \[H, W, 3\]"):
        Feature("video", (48, 64))
    with pytest.raises(FeatureError, match=r"shape: numeric features need a 1-d shape"):
        Feature("float32", (2, 2))
    with pytest.raises(FeatureError, match=r"shape: sizes must be positive"):
        Feature("int64", (0,))


def test_video_path_required_with_video_features() -> None:
    raw = json.loads((LEROBOT / "video/meta/info.json").read_text())
    raw["video_path"] = None
    with pytest.raises(DatasetError, match=r"x\.json: video_path: missing"):
        DatasetInfo.from_dict(raw, where="x.json")

"""Tests of the writer's cameras (dockrl/datasets/lerobot/_cameras.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dockrl.datasets.lerobot._cameras import Cameras
from dockrl.datasets.lerobot._video_files import Span
from dockrl.datasets.lerobot.info import DatasetInfo, Feature, default_features
from dockrl.datasets.lerobot.video import VideoConfig

CAM = Feature("video", (16, 16, 3), ["height", "width", "channels"])


def _cameras(tmp_path: Path, keys: str = "ab", **camera_video: VideoConfig) -> Cameras:
    cams = dict.fromkeys(keys, CAM)
    info = DatasetInfo(fps=4, features={**cams, **default_features()})
    config = VideoConfig(codec="libx264", preset="ultrafast")
    return Cameras(tmp_path / "ds", tmp_path, info, cams, config, camera_video)


def test_each_camera_takes_its_own_settings_or_the_writer_s(tmp_path: Path) -> None:
    own = VideoConfig(codec="libx264", preset="veryfast")
    cams = _cameras(tmp_path, b=own)
    assert cams.files["a"].config.preset == "ultrafast" and cams.files["b"].config is own


def test_an_episode_s_own_span_ends_n_frames_after_its_start(tmp_path: Path) -> None:
    cams = _cameras(tmp_path, "a")
    cams.start(["a"])
    assert list(cams.starts) == ["a"]
    frame = np.zeros((16, 16, 3), np.uint8)
    for _ in range(6):
        cams.encoder("a").add(frame)
    assert cams.own_span("a", 6) == Span(0, 0, 0.0, 1.5)  # 6 frames at 4 fps
    cams.new_episode()
    assert cams.starts == {}
    cams.start(["a"])  # appended to the open file, after the first episode
    assert cams.starts["a"].from_timestamp == 1.5
    cams.roll()
    cams.start(["a"])  # a new file
    assert (cams.starts["a"].file, cams.starts["a"].from_timestamp) == (1, 0.0)
    cams.encoder("a").add(frame)
    cams.close()
    features = {"a": CAM}
    cams.with_video_info(features)
    assert features["a"].info is not None and features["a"].info["video.codec"] == "h264"
    assert sorted(p.name for p in cams.records()) == ["file-000.mp4", "file-001.mp4"]

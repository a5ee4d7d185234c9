"""The checks of a whole episode for DatasetWriter.add_episode: columns, tasks,
timestamps, reused pixels' statistics and streamed frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.lerobot._episode_input import (
    COPYABLE_STATS,
    encode_frames,
    episode_timestamps,
    is_encoded,
    numeric_columns,
    reused_pixel_stats,
    task_indices,
)
from dockrl.datasets.lerobot._video_files import SourceVideo
from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.stats import ImageHistogram
from dockrl.datasets.lerobot.tables import decode_png
from dockrl.datasets.lerobot.values import EpisodeTasks
from dockrl.errors import DatasetError, FeatureError

FEATS = {
    "observation.state": Feature("float32", (2,)),
    "action": Feature("int64", (1,)),
    "cam": Feature("image", (4, 4, 3)),
}
IMAGE, VIDEO = Feature("image", (4, 4, 3)), Feature("video", (4, 4, 3))


def test_numeric_columns_are_checked_and_given_stats_kept() -> None:
    cols = {"observation.state": np.arange(6).reshape(3, 2), "action": [0, 1, 2]}
    given = {"action": {"max": np.array([9])}, "timestamp": {"min": np.array([0.0])}}
    out, stats = numeric_columns(FEATS, cols, 3, {**given, "index": {}}, "ep 0")
    assert sorted(out) == ["action", "observation.state"]  # no visual feature
    assert out["observation.state"].dtype == np.float32
    assert stats["action"] is given["action"] and stats["timestamp"] is given["timestamp"]
    assert stats["observation.state"]["max"].tolist() == [4.0, 5.0]  # computed
    assert "index" not in stats and set(COPYABLE_STATS) == {"timestamp", "frame_index"}
    with pytest.raises(FeatureError, match=r"^ep 0: action: expected shape \[3, 1\]"):
        numeric_columns(FEATS, {**cols, "action": [0, 1]}, 3, {}, "ep 0")


def test_task_indices_and_timestamps() -> None:
    ids = {"a": 0, "b": 1}
    assert task_indices(["b", "b", "a"], ids.__getitem__).tolist() == [1, 1, 0]
    tasks = EpisodeTasks(["b", "a"], np.array([[0], [1], [1]]))
    assert task_indices(tasks, ids.__getitem__).tolist() == [1, 0, 0]
    assert episode_timestamps({}, 2, 4, "ep").tolist() == [0.0, 0.25]
    given = episode_timestamps({"timestamp": [[0.5], [0.75]]}, 2, 4, "ep")
    assert given.shape == (2,) and given.tolist() == [0.5, 0.75]
    with pytest.raises(FeatureError, match=r"^ep: timestamp: expected shape \[2, 1\]"):
        episode_timestamps({"timestamp": [0.5]}, 2, 4, "ep")


def test_reused_pixels_need_a_histogram_or_stats_of_the_right_kind(tmp_path: Path) -> None:
    seg = SourceVideo(tmp_path / "x.mp4", 0.0, 1.0)
    png = np.array([b"x"], dtype=object)
    hist, stats = ImageHistogram(), {"max": np.ones((3, 1, 1))}
    assert is_encoded(png) and not is_encoded(np.zeros((1, 4, 4, 3), np.uint8))
    assert reused_pixel_stats("cam", seg, VIDEO, {"cam": hist}, {"cam": stats}, "w") is hist
    assert reused_pixel_stats("cam", png, IMAGE, {}, {"cam": stats}, "w") is stats
    with pytest.raises(DatasetError, match=r"^w: reused pixels need histograms\['cam'\]"):
        reused_pixel_stats("cam", png, IMAGE, {}, {}, "w")
    with pytest.raises(FeatureError, match=r"^w: a image feature cannot take SourceVideo"):
        reused_pixel_stats("cam", seg, IMAGE, {"cam": hist}, {}, "w")
    with pytest.raises(FeatureError, match=r"^w: a video feature cannot take ndarray"):
        reused_pixel_stats("cam", png, VIDEO, {"cam": hist}, {}, "w")


def test_encode_frames_streams_to_an_encoder_or_to_png() -> None:
    frames = [np.full((4, 4, 3), 10 * k, np.uint8) for k in range(3)]
    sent: list[np.ndarray] = []
    hist, pngs = encode_frames(iter(frames), VIDEO, 3, "w", sent.append)
    assert pngs is None and [int(f[0, 0, 0]) for f in sent] == [0, 10, 20]
    assert hist.frames == 3
    hist, pngs = encode_frames(iter(frames), IMAGE, 3, "w")
    assert pngs is not None
    np.testing.assert_array_equal(decode_png(pngs[2], "w"), frames[2])
    with pytest.raises(FeatureError, match=r"^w: 2 frames for 3 rows"):
        encode_frames(iter(frames[:2]), IMAGE, 3, "w")
    with pytest.raises(FeatureError, match=r"^w: more frames for 2 rows"):
        encode_frames(iter(frames), IMAGE, 2, "w")
    with pytest.raises(FeatureError, match=r"^w: frame 0: "):
        encode_frames(iter([np.zeros((2, 2, 3), np.uint8)]), IMAGE, 1, "w")

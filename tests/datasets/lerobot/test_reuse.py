"""Tests of dockrl.datasets.lerobot.reuse: reused encoded pixels, or a filtered/flipped frames."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from dockrl.datasets.lerobot._video_files import SourceVideo
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.reuse import PixelSource
from tests.pipeline.stages.discretize_support import FIXTURES, forward_dataset, image, ramp

KEY = "observation.images.head"


def test_unchanged_video_pixels_are_the_source_segment_with_its_histogram(tmp_path: Path) -> None:
    root = forward_dataset(tmp_path / "v", [ramp(5), ramp(3)], video=True)
    reader = DatasetReader(root)
    src = PixelSource(reader)
    assert src.stored and not src.copy_stats
    ep = reader.episode(1, decode_video=False)
    px = src.episode(1, ep.frames)[KEY]
    assert px.reused and isinstance(px.value, SourceVideo)
    assert px.value == reader.source_video(1, KEY) and px.value.from_timestamp == 1.0
    assert px.histogram is not None and px.histogram.frames == 3
    want = np.zeros((3, 256), np.int64)
    for k in range(3):
        img = image(1, k)
        for c in range(3):
            want[c] += np.bincount(img[..., c].ravel(), minlength=256)
    np.testing.assert_array_equal(px.histogram.counts, want)


def test_changed_pixels_stream_kept_frames_flipped(tmp_path: Path) -> None:
    root = forward_dataset(tmp_path / "i", [ramp(5)])  # image mode: lossless PNG
    reader = DatasetReader(root)
    ep = reader.episode(0, decode_video=False, decode_images=False)
    assert ep.frames[KEY].dtype == object and isinstance(ep.frames[KEY][0], bytes)
    keep = np.array([True, False, True, True, False])
    px = PixelSource(reader).episode(0, ep.frames, keep, flip=True)[KEY]
    assert not px.reused and isinstance(px.value, Iterator)
    got = np.stack(list(px.value))
    np.testing.assert_array_equal(got, np.stack([image(0, k)[:, ::-1] for k in (0, 2, 3)]))


def test_a_source_without_histograms_decodes_or_copies_stats() -> None:
    reader = DatasetReader(FIXTURES / "video")  # written by lerobot
    ep = reader.episode(0, decode_video=False)
    decoded = PixelSource(reader)
    assert not decoded.stored
    px = decoded.episode(0, ep.frames)[KEY]
    assert px.histogram is not None and px.histogram.frames == reader.episodes[0].length
    copied = PixelSource(reader, copy_stats=True)
    px = copied.episode(0, ep.frames)[KEY]
    assert px.histogram is None and px.stats is not None
    np.testing.assert_array_equal(px.stats["mean"], reader.episode_stats(0)[KEY]["mean"])
    np.testing.assert_array_equal(copied.dataset_stats()[KEY]["q99"], reader.stats[KEY]["q99"])

"""Recordings with two cameras at different rates, sizes and encodings, end to end.

``head`` is a 48x64 raw rgb8 camera at every step (10 Hz); ``wrist`` a 32x40
JPEG camera at every other step (5 Hz, ``tests/mcap_builders.WRIST``). The
frames are clocked by the action topic (+2 ms after each step's images), so
the wrist image a frame joins is as old as 2 ms (even steps) or 102 ms (odd
steps): ``max_age = 0.15`` keeps every frame, ``0.05`` drops the odd ones as
``stale``. Checked: ingest (features, videos, sync, stats, report), sharded
ingest, discretize, augment --mirror, merge and the viewer.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import av
import numpy as np
import pytest

from dockrl.datasets.lerobot.merge import merge_datasets
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.errors import EncodingError
from dockrl.pipeline.stages.augment import augment_dataset
from dockrl.pipeline.stages.discretize import discretize_dataset
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from dockrl.viewer.page import write_viewer
from tests.mcap_builders import (
    WRIST,
    Camera,
    docking_messages,
    frame_image,
    topic_map_toml,
    write_ros2,
)
from tests.pipeline.stages.discretize_support import tree_hashes
from tests.viewer.support import embedded

HEAD_SIZE = (48, 64)
KEYS = ("observation.images.head", "observation.images.wrist")
WRIST_TOPIC = WRIST.topic
VIDEO_MAE = 8.0  # mean abs error (0..255) allowed after AV1 at ingest's defaults


def _recording(path: Path, steps: int, i: int = 0) -> Path:
    msgs = docking_messages(steps, start=10**18 + i * 10**12, camera=HEAD_SIZE, cameras=[WRIST])
    return write_ros2(path, msgs)


def _map(tmp_path: Path, wrist_max_age: float = 0.15) -> Path:
    path = tmp_path / f"map-{wrist_max_age}.toml"
    path.write_text(topic_map_toml("ros2", cameras={"wrist": wrist_max_age}))
    return path


def _video_frames(path: Path) -> np.ndarray:
    """Every frame of a video file, decoded (no episode bounds)."""
    with av.open(str(path)) as container:
        return np.stack([f.to_ndarray(format="rgb24") for f in container.decode(video=0)])


def _videos(root: Path, key: str) -> list[Path]:
    return sorted((root / "videos" / key).rglob("*.mp4"))


@pytest.fixture(scope="module")
def two_camera(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two recordings (6 and 4 steps) ingested in video mode: a 2-episode dataset."""
    base = tmp_path_factory.mktemp("cams")
    files = [_recording(base / f"rec-{i}.mcap", n, i) for i, n in enumerate((6, 4))]
    ingest(files, _map(base), base / "ds", IngestOptions(workers=0, encoder_threads=1))
    return base / "ds"


def test_image_mode_joins_each_camera_as_of_the_frame_time(tmp_path: Path) -> None:
    rec = _recording(tmp_path / "rec.mcap", 10)
    res = ingest([rec], _map(tmp_path), tmp_path / "ds", IngestOptions(workers=0, image_mode=True))
    assert res.summary["frames"] == 10 and res.summary["dropped"] == {}
    ages = res.report["files"][0]["sync_age_s"]
    assert ages[WRIST_TOPIC]["p95"] == pytest.approx(0.102, abs=1e-3)  # the odd steps
    assert ages["/camera/head/image_raw"]["p95"] == pytest.approx(0.002, abs=1e-6)
    ep = DatasetReader(res.output).episode(0)
    head, wrist = ep.frames[KEYS[0]], ep.frames[KEYS[1]]
    assert head.shape == (10, *HEAD_SIZE, 3) and wrist.shape == (10, *WRIST.size, 3)
    for k in range(10):
        np.testing.assert_array_equal(head[k], frame_image(k, *HEAD_SIZE))
        # the latest wrist image at or before the frame: step k rounded down to even (JPEG)
        err = [
            np.abs(wrist[k].astype(float) - frame_image(j, *WRIST.size)).mean() for j in range(10)
        ]
        assert int(np.argmin(err)) == k - k % 2, (k, err)
        assert min(err) < 3.0


def test_a_stale_camera_drops_the_frame(tmp_path: Path) -> None:
    rec = _recording(tmp_path / "rec.mcap", 10)
    res = ingest(
        [rec], _map(tmp_path, 0.05), tmp_path / "ds", IngestOptions(workers=0, image_mode=True)
    )
    assert res.summary["frames"] == 5
    assert res.report["files"][0]["dropped"] == {f"stale:{WRIST_TOPIC}": 5}
    assert res.summary["dropped"] == {f"stale:{WRIST_TOPIC}": 5}
    ep = DatasetReader(res.output).episode(0)
    np.testing.assert_allclose(
        ep.frames["observation.state"][:, 0], 100.0 - 10 * np.arange(0, 10, 2)
    )
    for i, k in enumerate(range(0, 10, 2)):
        np.testing.assert_array_equal(ep.frames[KEYS[0]][i], frame_image(k, *HEAD_SIZE))


def test_a_camera_that_starts_late_drops_frames_as_missing(tmp_path: Path) -> None:
    msgs = docking_messages(6, start=10**18, camera=HEAD_SIZE, cameras=[WRIST])
    first_wrist = 10**18 + 200_000_000  # the wrist's images of steps 0 (and 1) are gone
    msgs = [m for m in msgs if m.topic != WRIST_TOPIC or m.log_time >= first_wrist]
    rec = write_ros2(tmp_path / "rec.mcap", msgs)
    res = ingest([rec], _map(tmp_path), tmp_path / "ds", IngestOptions(workers=0, image_mode=True))
    assert res.summary["dropped"] == {f"missing:{WRIST_TOPIC}": 2}
    ep = DatasetReader(res.output).episode(0)
    np.testing.assert_array_equal(ep.frames[KEYS[0]][0], frame_image(2, *HEAD_SIZE))


def test_second_camera_size_is_checked_across_shards(tmp_path: Path) -> None:
    a = _recording(tmp_path / "a.mcap", 4)
    small = Camera(WRIST.name, (16, 16), every=2, kind="jpeg")
    msgs = docking_messages(4, start=10**18, camera=HEAD_SIZE, cameras=[small])
    b = write_ros2(tmp_path / "b.mcap", msgs)
    match = rf"b\.mcap: topic {WRIST_TOPIC}: image size \[16, 16, 3\] differs from \[32, 40, 3\]"
    with pytest.raises(EncodingError, match=match):
        ingest([a, b], _map(tmp_path), tmp_path / "ds", IngestOptions(workers=2, image_mode=True))
    assert not (tmp_path / "ds").exists()


def test_ingest_writes_one_video_feature_per_camera(two_camera: Path) -> None:
    info = json.loads((two_camera / "meta" / "info.json").read_text())
    assert [k for k in info["features"] if k.startswith("observation.images.")] == list(KEYS)
    assert info["features"][KEYS[0]]["dtype"] == "video"
    assert info["features"][KEYS[0]]["shape"] == [*HEAD_SIZE, 3]
    assert info["features"][KEYS[1]]["shape"] == [*WRIST.size, 3]
    assert info["features"][KEYS[1]]["info"]["video.height"] == WRIST.size[0]
    reader = DatasetReader(two_camera)
    assert [e.length for e in reader.episodes] == [6, 4]
    for key, size in zip(KEYS, (HEAD_SIZE, WRIST.size), strict=True):
        files = _videos(two_camera, key)
        assert files, key
        frames = np.concatenate([_video_frames(p) for p in files])
        assert frames.shape == (10, *size, 3), key  # decoded frames = the episodes' lengths
        steps = [*range(6), *range(4)]
        wanted = [k if key == KEYS[0] else k - k % 2 for k in steps]
        want = np.stack([frame_image(k, *size) for k in wanted])
        mae = np.abs(frames.astype(float) - want).mean(axis=(1, 2, 3))
        assert mae.max() < VIDEO_MAE, (key, mae)
        for e, length in enumerate((6, 4)):  # one video file per recording
            src = reader.source_video(e, key)
            assert src.from_timestamp == 0.0
            assert len(_video_frames(src.path)) == length, (key, e)


def test_per_camera_image_stats(two_camera: Path) -> None:
    reader = DatasetReader(two_camera)
    stats = reader.stats
    for key, size in zip(KEYS, (HEAD_SIZE, WRIST.size), strict=True):
        mean = stats[key]["mean"].reshape(3)
        assert int(stats[key]["count"][0]) == 10, key
        # green is 5 * column (mod 256) at every step: its mean depends on the width only
        green = frame_image(0, *size)[..., 1].mean() / 255
        assert mean[1] == pytest.approx(green, abs=0.02), key
        assert mean[2] == pytest.approx(200 / 255, abs=0.02), key
    red = [reader.episode_stats(1)[k]["mean"].reshape(3)[0] * 255 for k in KEYS]
    assert red[0] == pytest.approx(np.mean([0, 10, 20, 30]), abs=2)  # head: steps 0..3
    assert red[1] == pytest.approx(np.mean([0, 0, 20, 20]), abs=2)  # wrist: 0, 0, 2, 2


def test_sharded_ingest_is_byte_identical(tmp_path: Path) -> None:
    files = [_recording(tmp_path / f"rec-{i}.mcap", n, i) for i, n in enumerate((3, 5, 4))]
    tm = _map(tmp_path)
    one = ingest(files, tm, tmp_path / "w1", IngestOptions(workers=1, encoder_threads=1)).output
    two = ingest(files, tm, tmp_path / "w2", IngestOptions(workers=2, encoder_threads=1)).output
    reference = tree_hashes(one)
    assert {k for p in reference for k in KEYS if p.startswith(f"videos/{k}/")} == set(KEYS)
    assert tree_hashes(two) == reference


def test_discretize_links_both_videos(two_camera: Path, tmp_path: Path) -> None:
    out = discretize_dataset(two_camera, tmp_path / "disc", "dock-forward", coverage=False).output
    for key in KEYS:
        src, dst = _videos(two_camera, key), _videos(out, key)
        assert [p.relative_to(two_camera) for p in src] == [p.relative_to(out) for p in dst]
        for a, b in zip(src, dst, strict=True):
            assert os.path.samefile(a, b), (a, b)  # a hard link, so byte-identical
    reader = DatasetReader(out)
    assert all(set(ep.videos) == set(KEYS) for ep in reader.episodes)


def test_augment_mirror_flips_both_cameras(two_camera: Path, tmp_path: Path) -> None:
    disc = discretize_dataset(two_camera, tmp_path / "disc", "dock-forward", coverage=False)
    res = augment_dataset(disc.output, tmp_path / "aug", mirror=True)
    reader = DatasetReader(res.output)
    source = DatasetReader(disc.output)
    transforms = [reader.sidecar.provenance(i).transform for i in range(reader.num_episodes)]
    mirrored = [i for i, t in enumerate(transforms) if t == "mirror"]
    assert len(mirrored) == source.num_episodes
    for i in mirrored:
        origin = reader.sidecar.provenance(i)
        src_index = transforms[:i].count("identity") - 1  # the identity copy just before
        assert reader.episode(i - 1).length == reader.episode(i).length, origin
        for key in KEYS:
            flipped = np.stack(list(reader.iter_video_frames(i, key)))
            plain = np.stack(list(source.iter_video_frames(src_index, key)))
            to_flip = np.abs(flipped.astype(float) - plain[:, :, ::-1]).mean()
            to_plain = np.abs(flipped.astype(float) - plain).mean()
            assert to_flip < VIDEO_MAE < to_plain, (key, to_flip, to_plain)


def test_merge_keeps_both_cameras(two_camera: Path, tmp_path: Path) -> None:
    other = ingest(
        [_recording(tmp_path / "rec.mcap", 3, 7)],
        _map(tmp_path),
        tmp_path / "other",
        IngestOptions(workers=0, encoder_threads=1),
    ).output
    merged = merge_datasets([two_camera, other], tmp_path / "merged").output
    reader = DatasetReader(merged)
    assert [e.length for e in reader.episodes] == [6, 4, 3]
    parts = [
        (DatasetReader(two_camera), 0),
        (DatasetReader(two_camera), 1),
        (DatasetReader(other), 0),
    ]
    for i, (src, j) in enumerate(parts):
        assert set(reader.episodes[i].videos) == set(KEYS)
        for key in KEYS:
            got = np.stack(list(reader.iter_video_frames(i, key)))
            np.testing.assert_array_equal(got, np.stack(list(src.iter_video_frames(j, key))))


def test_viewer_lists_both_cameras(two_camera: Path, tmp_path: Path) -> None:
    res = write_viewer(two_camera, tmp_path / "view")
    blocks = embedded(res.index_html)
    for i in (0, 1):
        cams = blocks[f"dockrl-episode-{i}"]["cameras"]
        assert list(cams) == list(KEYS)
        for key in KEYS:
            assert cams[key]["kind"] == "video"
            path = (res.index_html.parent / cams[key]["src"]).resolve()
            assert path == _videos(two_camera, key)[i].resolve()

"""Caps on declared sizes (issue 19, item 5): chunks, images, the topic map's [limits]."""

from __future__ import annotations

import bz2
from pathlib import Path
from types import SimpleNamespace

import lz4.frame
import numpy as np
import pytest
import zstandard

from dockrl.datasets.lerobot.tables import decode_png
from dockrl.datasets.lerobot.video import _cap_pixels
from dockrl.datasets.recordings.limits import (
    Limits,
    check_chunk_size,
    encoded_image_size,
    inflate,
    limits_from_table,
)
from dockrl.datasets.recordings.mcap import McapSource
from dockrl.datasets.recordings.messages import decode_image
from dockrl.datasets.recordings.model import SourceMessage
from dockrl.datasets.recordings.rosbag import Ros1Bag
from dockrl.datasets.recordings.topic_map import parse_topic_map
from dockrl.errors import (
    DatasetError,
    LimitError,
    McapFormatError,
    SourceError,
    TopicMapError,
    VideoError,
)
from tests.bombs import jpeg_claiming, mcap_bomb, png_claiming, ros1_bomb
from tests.ros_builders import turtle_messages, write_ros1

RAW = bytes(range(256)) * 40
PACKED = {"zstd": zstandard.compress(RAW), "lz4": lz4.frame.compress(RAW), "bz2": bz2.compress(RAW)}


@pytest.mark.parametrize("compression", sorted(PACKED))
def test_inflate_stops_at_the_declared_size(compression: str) -> None:
    data = PACKED[compression]
    assert inflate("c", compression, data, len(RAW), Limits()) == RAW
    with pytest.raises(SourceError, match=r"c: inflates to more than the 100 bytes it declares"):
        inflate("c", compression, data, 100, Limits())
    with pytest.raises(McapFormatError, match=r"inflates to 10240 bytes, less than the 20000"):
        inflate("c", compression, data, 20000, Limits(), McapFormatError)
    with pytest.raises(SourceError, match=rf"c: {compression} data does not inflate"):
        inflate("c", compression, b"\x00garbage" * 4, 1000, Limits())


def test_chunk_caps_and_unknown_compression() -> None:
    small = Limits(max_chunk_mb=0.001)
    with pytest.raises(LimitError, match=r"c: declares 0.0 MiB uncompressed, over the limit of"):
        inflate("c", "zstd", PACKED["zstd"], len(RAW), small)
    check_chunk_size("c", 512 * 2**20, Limits())  # the default cap itself is allowed
    with pytest.raises(LimitError, match=r"raise \[limits\] max_chunk_mb in the topic map"):
        check_chunk_size("c", 512 * 2**20 + 1, Limits())
    with pytest.raises(SourceError, match=r"unsupported compression 'brotli'"):
        inflate("c", "brotli", b"", 3, Limits())
    assert inflate("c", "", b"abc", 3, Limits()) == b"abc"


def test_raising_the_cap_reads_a_big_chunk(tmp_path: Path) -> None:
    path = mcap_bomb(tmp_path / "b.mcap", 3 * 2**20)  # a 3 MiB message
    with pytest.raises(LimitError, match=r"chunk #1 in file order: declares 3.0 MiB"):
        McapSource(path, limits=Limits(max_chunk_mb=2))
    with McapSource(path, limits=Limits(max_chunk_mb=4)) as src:
        (msg,) = list(src.iter_messages(["/state"]))
    assert len(msg.data) == 3 * 2**20


def test_ros1_chunk_cap(tmp_path: Path) -> None:
    bag = write_ros1(tmp_path / "t.bag", turtle_messages(), compression="lz4")
    padded = ros1_bomb(bag, tmp_path / "p.bag", 2 * 2**20)
    with pytest.raises(LimitError, match=r"p.bag: chunk at byte \d+: declares 2.\d MiB"):
        Ros1Bag(padded, Limits(max_chunk_mb=1))
    with Ros1Bag(padded, Limits(max_chunk_mb=3)) as src:
        assert sum(1 for _ in src.iter_messages(list(src.channels))) == 110


def test_image_headers() -> None:
    assert encoded_image_size(png_claiming(7, 5)) == (7, 5)
    assert encoded_image_size(jpeg_claiming(640, 480)) == (640, 480)
    assert encoded_image_size(b"\xff\xd8\xff\xe0\x00\x04ab" + jpeg_claiming(9, 8)[2:]) == (9, 8)
    assert encoded_image_size(b"not an image") is None


@pytest.mark.parametrize("fmt", ["png", "jpeg"])
def test_decode_image_refuses_a_claim_over_the_cap(fmt: str) -> None:
    data = png_claiming(12000, 9000) if fmt == "png" else jpeg_claiming(12000, 9000)
    msg = SourceMessage("r.mcap", "/cam", 5, b"", lambda _: {"format": fmt, "data": data})
    with pytest.raises(LimitError, match=rf"r.mcap: topic /cam: log_time 5: {fmt} image: image"):
        decode_image(msg)
    with pytest.raises(LimitError, match=r"raise \[limits\] max_image_megapixels"):
        decode_image(msg, Limits(max_image_megapixels=50))
    raw = {"width": 4000, "height": 3000, "encoding": "mono8", "data": b""}
    small = SourceMessage("r.mcap", "/cam", 6, b"", lambda _: raw)
    with pytest.raises(LimitError, match=r"raw image: image of 4000x3000 pixels \(12.0 mega"):
        decode_image(small, Limits(max_image_megapixels=10))


def test_dataset_images_are_checked_against_the_shape_and_the_cap() -> None:
    import cv2

    ok, png = cv2.imencode(".png", np.zeros((5, 7, 3), np.uint8))
    assert ok
    assert decode_png(png.tobytes(), "x", (5, 7, 3)).shape == (5, 7, 3)
    with pytest.raises(DatasetError, match=r"x: image of 7x5 pixels, but the feature's shape"):
        decode_png(png.tobytes(), "x", (6, 7, 3))
    with pytest.raises(DatasetError, match=r"x: image of 20000x20000 pixels: over the limit"):
        decode_png(png_claiming(20000, 20000), "x")


def test_video_streams_over_the_cap_are_not_decoded() -> None:
    ctx = SimpleNamespace(width=20000, height=20000, options={})
    with pytest.raises(VideoError, match=r"v.mp4: video frames of 20000x20000 pixels \(400.0"):
        _cap_pixels("v.mp4", ctx)
    ctx = SimpleNamespace(width=64, height=48, options={"threads": "1"})
    _cap_pixels("v.mp4", ctx)
    assert ctx.options == {"threads": "1", "max_pixels": str(100_000_000)}


BASE = {"fps": 10, "task": "t", "clock": {"topic": "/a"}, "state": {"topic": "/s", "fields": ["x"]}}


@pytest.mark.parametrize(
    ("table", "problem"),
    [
        (3, r"m.toml: limits: expected a table"),
        ({"max_chunks": 1}, r"limits.max_chunks: unknown key \(allowed:"),
        ({"max_chunk_mb": 0}, r"limits.max_chunk_mb: expected a positive number, got 0"),
        ({"max_image_megapixels": True}, r"limits.max_image_megapixels: expected a positive"),
    ],
)
def test_limits_table_errors(table: object, problem: str) -> None:
    with pytest.raises(TopicMapError, match=problem):
        limits_from_table(table, "m.toml")


def test_topic_map_limits() -> None:
    data = {**BASE, "action": {"topic": "/a", "field": "data", "names": ["F", "B"]}}
    assert parse_topic_map(data, "m.toml").limits == Limits()
    data["limits"] = {"max_chunk_mb": 2048, "max_image_megapixels": 400}
    assert parse_topic_map(data, "m.toml").limits == Limits(2048, 400)
    data["limits"] = {"max_chunk_mb": -1}
    with pytest.raises(TopicMapError, match=r"m.toml: limits.max_chunk_mb: expected a positive"):
        parse_topic_map(data, "m.toml")

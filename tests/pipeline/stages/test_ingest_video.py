"""Tests of compressed-video cameras in ingest (dockrl.pipeline.stages.ingest_video).

A ``foxglove.CompressedVideo`` camera whose packets are the frames is remuxed
(nothing decoded but keyframes, nothing encoded); where passthrough cannot apply
the camera is decoded from its last keyframe and re-encoded in its own codec.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.video import VideoEncoder
from dockrl.datasets.recordings.video_packets import PacketDecoder, VideoPacket, is_keyframe
from dockrl.errors import EncodingError
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from tests.mcap_builders import (
    MS,
    TOPICS,
    as_video,
    docking_messages,
    encode_packets,
    frame_image,
    topic_map_toml,
    write_json,
    write_protobuf,
    write_ros2,
)

SIZE = (48, 64)
HEAD = "observation.images.head"
WRITERS = {"protobuf": write_protobuf, "ros2": write_ros2, "json": write_json}


def _decoded(packets: list[bytes], codec: str = "h264") -> list[np.ndarray]:
    dec = PacketDecoder(codec, "test")
    out: list[np.ndarray] = []
    for i, data in enumerate(packets):
        out += dec.decode(VideoPacket(data, codec, is_keyframe(data, codec), i))
    return out


def _recording(tmp_path: Path, kind: str = "h264", steps: int = 12, gop: int = 5, **kw):
    msgs = as_video(docking_messages(steps, camera=SIZE, **kw), kind, gop=gop)
    return msgs, write_protobuf(tmp_path / "rec.mcap", msgs)


def _map(tmp_path: Path, flavor: str = "protobuf", **kw) -> Path:
    path = tmp_path / "map.toml"
    path.write_text(topic_map_toml(flavor, **kw))
    return path


def _frames(out: Path, episode: int = 0) -> list[np.ndarray]:
    return list(DatasetReader(out).iter_video_frames(episode, HEAD))


@pytest.fixture
def no_encoding(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail if anything encodes a video frame."""

    def refuse(self: VideoEncoder, image: object) -> None:
        raise AssertionError("a frame was encoded")

    monkeypatch.setattr(VideoEncoder, "add", refuse)


@pytest.mark.parametrize(("kind", "codec"), [("h264", "h264"), ("h265", "hevc"), ("av1", "av1")])
def test_packets_that_are_the_frames_are_remuxed_not_encoded(
    tmp_path: Path, no_encoding: None, kind: str, codec: str
) -> None:
    msgs, rec = _recording(tmp_path, kind)
    result = ingest([rec], _map(tmp_path), tmp_path / "out")
    video = result.report["files"][0]["video"][TOPICS["image"]]
    assert video == {
        "packets": 12,
        "passthrough_frames": 12,
        "decoded_frames": 0,
        "reencoded_because": None,
    }
    info = json.loads((tmp_path / "out/meta/info.json").read_text())["features"][HEAD]["info"]
    assert info["video.codec"] == codec and (info["video.height"], info["video.width"]) == SIZE
    packets = [m.value for m in msgs if m.topic == TOPICS["image"]]
    want = _decoded(packets, codec)
    got = _frames(tmp_path / "out")
    assert len(got) == len(want) == 12
    for a, b in zip(got, want, strict=True):  # the recorded pixels exactly: nothing re-encoded
        np.testing.assert_array_equal(a, b)


def test_passthrough_in_every_encoding_and_statistics_from_the_keyframes(
    tmp_path: Path, no_encoding: None
) -> None:
    msgs = as_video(docking_messages(10, camera=SIZE), "h264", gop=4)
    packets = [m.value for m in msgs if m.topic == TOPICS["image"]]
    keyframes = [
        img for img, p in zip(_decoded(packets), packets, strict=True) if is_keyframe(p, "h264")
    ]
    assert len(keyframes) == 3  # frames 0, 4, 8
    for flavor, write in WRITERS.items():
        rec = write(tmp_path / f"{flavor}.mcap", msgs)
        out = tmp_path / f"out-{flavor}"
        ingest([rec], _map(tmp_path, flavor), out)
        stats = DatasetReader(out).episode_stats(0)[HEAD]
        want = np.stack(keyframes).astype(np.float64)
        np.testing.assert_allclose(
            np.asarray(stats["mean"]).reshape(-1), want.mean(axis=(0, 1, 2)) / 255, rtol=1e-6
        )
        assert len(_frames(out)) == 10


def test_a_dropped_frame_switches_to_decoding_and_reencodes_in_the_same_codec(
    tmp_path: Path,
) -> None:
    """State 5 arrives too late, so frame 5 is dropped: from there the packets are not the
    frames; the episode's first frames are decoded back from their remux and re-encoded."""
    msgs = as_video(docking_messages(12, camera=SIZE), "h264", gop=4)
    late = [
        m
        if not (m.topic == TOPICS["state"] and m.log_time == msgs[0].log_time + 500 * MS + MS)
        else type(m)(m.topic, m.log_time + 90 * MS, m.kind, m.value)
        for m in msgs
    ]
    late.sort(key=lambda m: m.log_time)
    rec = write_protobuf(tmp_path / "rec.mcap", late)
    result = ingest([rec], _map(tmp_path, state_max_age=0.05), tmp_path / "out")
    entry = result.report["files"][0]
    assert entry["frames"] == 11 and entry["dropped"] == {"stale:/perception/state": 1}
    video = entry["video"][TOPICS["image"]]
    assert video["passthrough_frames"] == 5 and video["decoded_frames"] == 6
    assert "one to one" in video["reencoded_because"]
    assert any("re-encoded" in w for w in entry["warnings"])
    info = json.loads((tmp_path / "out/meta/info.json").read_text())["features"][HEAD]["info"]
    assert info["video.codec"] == "h264"  # libx264, the recorded codec, not the AV1 default
    packets = [m.value for m in msgs if m.topic == TOPICS["image"]]
    want = [img for k, img in enumerate(_decoded(packets)) if k != 5]
    got = _frames(tmp_path / "out")
    assert len(got) == 11
    for a, b in zip(got, want, strict=True):  # re-encoded: close, not equal
        assert np.abs(a.astype(int) - b.astype(int)).mean() < 6


def test_an_episode_that_starts_between_keyframes_is_reencoded(tmp_path: Path) -> None:
    msgs = as_video(docking_messages(12, camera=SIZE, markers=(0, 6)), "h264", gop=4)
    rec = write_protobuf(tmp_path / "rec.mcap", msgs)
    extra = '[episodes]\nsplit = "marker"\ntopic = "/episode"\n'
    result = ingest([rec], _map(tmp_path, extra=extra), tmp_path / "out")
    video = result.report["files"][0]["video"][TOPICS["image"]]
    assert video["passthrough_frames"] == 6 and video["decoded_frames"] == 6
    assert video["reencoded_because"] == "an episode starts between keyframes"
    reader = DatasetReader(tmp_path / "out")
    assert reader.num_episodes == 2
    packets = [m.value for m in msgs if m.topic == TOPICS["image"]]
    want = _decoded(packets)
    np.testing.assert_array_equal(np.stack(_frames(tmp_path / "out", 0)), np.stack(want[:6]))
    second = _frames(tmp_path / "out", 1)
    assert len(second) == 6
    assert np.abs(np.stack(second).astype(int) - np.stack(want[6:]).astype(int)).mean() < 6


def test_frames_before_the_first_keyframe_are_dropped_as_undecodable(tmp_path: Path) -> None:
    msgs = as_video(docking_messages(12, camera=SIZE), "h264", gop=5)
    first_key = msgs[0].log_time + 5 * 100 * MS
    cut = [
        m
        for m in msgs
        if m.topic != TOPICS["image"] or m.log_time >= msgs[0].log_time + 2 * 100 * MS
    ]
    rec = write_protobuf(tmp_path / "rec.mcap", cut)
    result = ingest([rec], _map(tmp_path), tmp_path / "out")
    entry = result.report["files"][0]
    assert entry["dropped"]["undecodable:/camera/head/image_raw"] == 3  # packets 2, 3, 4
    assert entry["frames"] == 7  # from the keyframe at step 5 on
    assert first_key > 0
    assert len(_frames(tmp_path / "out")) == 7


def test_passthrough_false_decodes_and_encodes_with_the_default_codec(tmp_path: Path) -> None:
    _, rec = _recording(tmp_path)
    tmap = tmp_path / "map.toml"
    tmap.write_text(
        topic_map_toml("protobuf").replace(
            "max_age = 0.2\n", "max_age = 0.2\npassthrough = false\n", 1
        )
    )
    result = ingest([rec], tmap, tmp_path / "out")
    video = result.report["files"][0]["video"][TOPICS["image"]]
    assert video["passthrough_frames"] == 0 and video["decoded_frames"] == 12
    info = json.loads((tmp_path / "out/meta/info.json").read_text())["features"][HEAD]["info"]
    assert info["video.codec"] == "av1"
    assert result.report["files"][0]["warnings"] == []  # asked for: no warning


def test_workers_give_the_same_dataset(tmp_path: Path) -> None:
    recs = []
    for i in range(3):
        msgs = as_video(docking_messages(8, camera=SIZE, start=10**18 + i * 10**12), "h264", gop=4)
        recs.append(write_protobuf(tmp_path / f"r{i}.mcap", msgs))
    tmap = _map(tmp_path)
    for workers in (0, 1, 2):
        ingest(recs, tmap, tmp_path / f"w{workers}", IngestOptions(workers=workers))
    base = [_frames(tmp_path / "w0", e) for e in range(3)]
    for workers in (1, 2):
        for e in range(3):
            np.testing.assert_array_equal(
                np.stack(_frames(tmp_path / f"w{workers}", e)), np.stack(base[e])
            )


def test_a_corrupt_packet_and_an_unknown_format_are_one_line(tmp_path: Path) -> None:
    with pytest.raises(EncodingError, match="video format 'vp8'"):
        is_keyframe(b"\x00", "vp8")
    packets = encode_packets([frame_image(k, *SIZE) for k in range(3)])
    with pytest.raises(EncodingError, match="cannot decode the h264 packet"):
        PacketDecoder("h264", "cam").decode(
            VideoPacket(b"\x00\x00\x01\x65" + b"\xff" * 3, "h264", True, 0)
        )
    assert len(_decoded(packets)) == 3


def test_a_gop_longer_than_the_byte_cap_is_not_held(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With the packets since the keyframe let go, a switch mid-GOP cannot decode the
    frames up to the next keyframe: they are dropped, the rest re-encoded."""
    import dockrl.pipeline.stages.ingest_video as ingest_video

    monkeypatch.setattr(ingest_video, "MAX_GOP_BYTES", 1)
    msgs = as_video(docking_messages(12, camera=SIZE, markers=(0, 6)), "h264", gop=4)
    rec = write_protobuf(tmp_path / "rec.mcap", msgs)
    extra = '[episodes]\nsplit = "marker"\ntopic = "/episode"\n'
    result = ingest([rec], _map(tmp_path, extra=extra), tmp_path / "out")
    entry = result.report["files"][0]
    assert entry["dropped"] == {"undecodable:/camera/head/image_raw": 2}  # frames 6, 7
    assert entry["frames"] == 10
    assert len(_frames(tmp_path / "out", 1)) == 4  # from the keyframe at frame 8

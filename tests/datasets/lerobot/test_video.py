"""PyAV encode/decode: lerobot's codec settings, concatenated episodes, errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.lerobot.video import VideoConfig, VideoEncoder, decode_frames, probe_video_info
from dockrl.errors import VideoError

H, W, FPS = 32, 48, 4
LEROBOT_MP4 = (
    Path(__file__).resolve().parents[2]
    / "fixtures/lerobot-0.4.4-written/video/videos/observation.images.head/chunk-000/file-000.mp4"
)


def frame(k: int) -> np.ndarray:
    img = np.zeros((H, W, 3), dtype=np.uint8)
    img[..., 0] = 12 * k
    img[4:14, 2 + 2 * k : 12 + 2 * k, 1] = 240
    return img


def encode(path: Path, n: int, config: VideoConfig) -> VideoEncoder:
    enc = VideoEncoder(path, width=W, height=H, fps=FPS, config=config)
    for k in range(n):
        enc.add(frame(k))
    enc.close()
    return enc


@pytest.mark.parametrize(
    ("config", "codec"),
    [(VideoConfig(), "av1"), (VideoConfig(codec="libx264", preset="ultrafast"), "h264")],
)
def test_round_trip_is_close_and_info_is_lerobots(
    tmp_path: Path, config: VideoConfig, codec: str
) -> None:
    enc = encode(tmp_path / "v.mp4", 12, config)
    assert enc.frames == 12 and enc.size_in_mb > 0
    out = decode_frames(tmp_path / "v.mp4", from_timestamp=0.0, num_frames=12, fps=FPS)
    src = np.stack([frame(k) for k in range(12)])
    assert out.shape == src.shape and out.dtype == np.uint8
    assert np.abs(out.astype(float) - src).mean() < 6.0
    info = probe_video_info(tmp_path / "v.mp4")
    assert info == {
        "video.height": H,
        "video.width": W,
        "video.codec": codec,
        "video.pix_fmt": "yuv420p",
        "video.is_depth_map": False,
        "video.fps": FPS,
        "video.channels": 3,
        "has_audio": False,
    }


def test_decode_from_the_middle_returns_that_episode(tmp_path: Path) -> None:
    encode(tmp_path / "v.mp4", 12, VideoConfig())
    src = np.stack([frame(k) for k in range(12)])
    out = decode_frames(tmp_path / "v.mp4", from_timestamp=7 / FPS, num_frames=3, fps=FPS)
    dist = np.abs(out[:, None].astype(float) - src[None].astype(float)).mean(axis=(2, 3, 4))
    assert dist.argmin(axis=1).tolist() == [7, 8, 9]


def test_decodes_lerobot_written_av1() -> None:
    out = decode_frames(LEROBOT_MP4, from_timestamp=4.0, num_frames=10, fps=2)
    # episode 1, frame k: red = 20 k, green square at columns 10+k..20+k
    assert abs(int(out[3, 0, 0, 0]) - 60) <= 3
    assert out[3, 15, 14, 1] > 200 and out[3, 15, 5, 1] < 30


def test_config_options_and_bad_codec() -> None:
    assert VideoConfig(g=None, crf=None, preset=None).options() == {}
    with pytest.raises(VideoError, match=r"video\.codec: 'mpeg2' is not one of"):
        VideoConfig(codec="mpeg2")


def test_bad_frames_name_the_file(tmp_path: Path) -> None:
    enc = VideoEncoder(tmp_path / "v.mp4", width=W, height=H, fps=FPS, config=VideoConfig())
    with pytest.raises(VideoError, match=r"v\.mp4: expected an image of shape \(32, 48, 3\)"):
        enc.add(np.zeros((H, W), np.uint8))
    with pytest.raises(VideoError, match=r"v\.mp4: expected uint8 pixels, got float64"):
        enc.add(np.zeros((H, W, 3)))
    enc.abort()


def test_decode_errors(tmp_path: Path) -> None:
    with pytest.raises(VideoError, match=r"nope\.mp4: video file not found"):
        decode_frames(tmp_path / "nope.mp4", from_timestamp=0, num_frames=1, fps=FPS)
    (tmp_path / "junk.mp4").write_bytes(b"not a video at all")
    with pytest.raises(VideoError, match=r"junk\.mp4: cannot decode video"):
        decode_frames(tmp_path / "junk.mp4", from_timestamp=0, num_frames=1, fps=FPS)
    with pytest.raises(VideoError, match=r"junk\.mp4: cannot read video stream info"):
        probe_video_info(tmp_path / "junk.mp4")
    encode(tmp_path / "v.mp4", 4, VideoConfig())
    with pytest.raises(
        VideoError, match=r"v\.mp4: expected 6 frames from t=0\.5000s, the file has only 2"
    ):
        decode_frames(tmp_path / "v.mp4", from_timestamp=0.5, num_frames=6, fps=FPS)


def test_a_reused_buffer_is_encoded_as_it_was_when_added(tmp_path: Path) -> None:
    # frames go to the encoder thread; add() must copy, so the caller may reuse its array
    encode(tmp_path / "fresh.mp4", 6, VideoConfig())
    enc = VideoEncoder(tmp_path / "reused.mp4", width=W, height=H, fps=FPS, config=VideoConfig())
    buf = np.empty((H, W, 3), dtype=np.uint8)
    for k in range(6):
        buf[...] = frame(k)
        enc.add(buf)
    buf[...] = 0
    enc.close()
    fresh = decode_frames(tmp_path / "fresh.mp4", from_timestamp=0, num_frames=6, fps=FPS)
    reused = decode_frames(tmp_path / "reused.mp4", from_timestamp=0, num_frames=6, fps=FPS)
    assert np.array_equal(fresh, reused)
    assert enc.frames == 6 and not enc._thread.is_alive()


class _FailingStream:
    def encode(self, frame: object) -> list[object]:
        import av

        raise av.FFmpegError(22, "boom")


def test_an_encoder_thread_error_reaches_the_caller(tmp_path: Path) -> None:
    enc = VideoEncoder(tmp_path / "v.mp4", width=W, height=H, fps=FPS, config=VideoConfig())
    enc._stream = _FailingStream()
    enc.add(frame(0))
    with pytest.raises(VideoError, match=r"v\.mp4: encoding frame 0 failed: .*boom"):
        for k in range(1, 20):  # raised by a later add (the thread reports asynchronously) ...
            enc.add(frame(k))
        enc.close()  # ... or at the latest by close
    enc.abort()
    assert not enc._thread.is_alive()


def test_abort_joins_the_thread_and_refuses_more_frames(tmp_path: Path) -> None:
    enc = VideoEncoder(tmp_path / "v.mp4", width=W, height=H, fps=FPS, config=VideoConfig())
    for k in range(5):
        enc.add(frame(k))
    enc.abort()
    assert not enc._thread.is_alive()
    with pytest.raises(VideoError, match=r"v\.mp4: encoder is closed"):
        enc.add(frame(0))
    enc.close()  # idempotent after abort


def test_iter_frames_yields_one_frame_at_a_time_and_checks_the_count(tmp_path: Path) -> None:
    from dockrl.datasets.lerobot.video import iter_frames

    encode(tmp_path / "v.mp4", 12, VideoConfig(codec="libx264", preset="ultrafast"))
    it = iter_frames(tmp_path / "v.mp4", from_timestamp=2 / FPS, num_frames=4, fps=FPS)
    first = next(it)
    assert first.shape == (H, W, 3)
    rest = list(it)
    whole = decode_frames(tmp_path / "v.mp4", from_timestamp=2 / FPS, num_frames=4, fps=FPS)
    np.testing.assert_array_equal(np.stack([first, *rest]), whole)
    with pytest.raises(VideoError, match=r"v\.mp4: expected 5 frames from t=2\.0000s, .* only 4"):
        list(iter_frames(tmp_path / "v.mp4", from_timestamp=8 / FPS, num_frames=5, fps=FPS))


def test_link_or_copy(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    from dockrl.datasets.lerobot.video import link_or_copy

    src = tmp_path / "a.mp4"
    src.write_bytes(b"video bytes")
    assert link_or_copy(src, tmp_path / "x" / "b.mp4") is True
    assert (tmp_path / "x" / "b.mp4").stat().st_ino == src.stat().st_ino

    def no_links(*args: object) -> None:
        raise OSError(18, "Invalid cross-device link")

    monkeypatch.setattr(os, "link", no_links)
    assert link_or_copy(src, tmp_path / "c.mp4") is False
    assert (tmp_path / "c.mp4").read_bytes() == b"video bytes"
    assert (tmp_path / "c.mp4").stat().st_ino != src.stat().st_ino
    with pytest.raises(VideoError, match=r"missing\.mp4: video file not found"):
        link_or_copy(tmp_path / "missing.mp4", tmp_path / "d.mp4")

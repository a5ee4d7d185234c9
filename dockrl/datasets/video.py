"""Video encode / decode through PyAV, as lerobot 0.4.4 stores camera streams.

:class:`VideoConfig` holds the encoder settings (lerobot's defaults:
``libsvtav1``, ``yuv420p``, ``g=2``, ``crf=30``, preset 12; ``libx264`` is the
other option). :class:`VideoEncoder` appends RGB frames to one MP4 file as they
arrive — every episode of a file goes through the same encoder, one after the
other, so the file is the concatenation lerobot makes and an episode starts at
``frames_before / fps`` seconds. :func:`decode_frames` seeks to an episode's
``from_timestamp`` and returns its frames; :func:`probe_video_info` gives the
``info`` block of a video feature in ``info.json``.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from dockrl.errors import VideoError

# SVT-AV1 prints a banner on every encoder open unless told otherwise.
os.environ.setdefault("SVT_LOG", "1")

CODEC_NAMES: dict[str, str] = {"libsvtav1": "av1", "libx264": "h264"}


@dataclass(frozen=True)
class VideoConfig:
    """Encoder settings for video features.

    >>> VideoConfig().options()
    {'g': '2', 'crf': '30', 'preset': '12'}
    >>> VideoConfig(codec="libx264", preset="ultrafast").options()["preset"]
    'ultrafast'
    """

    codec: str = "libsvtav1"
    pix_fmt: str = "yuv420p"
    g: int | None = 2
    crf: int | None = 30
    preset: int | str | None = 12

    def __post_init__(self) -> None:
        if self.codec not in CODEC_NAMES:
            msg = f"video.codec: {self.codec!r} is not one of {sorted(CODEC_NAMES)}"
            raise VideoError(msg)

    def options(self) -> dict[str, str]:
        """The codec options passed to FFmpeg."""
        out: dict[str, str] = {}
        if self.g is not None:
            out["g"] = str(self.g)
        if self.crf is not None:
            out["crf"] = str(self.crf)
        if self.preset is not None:
            out["preset"] = str(self.preset)
        return out


def _check_frame(image: npt.ArrayLike, width: int, height: int, where: str) -> npt.NDArray[Any]:
    arr = np.asarray(image)
    if arr.shape != (height, width, 3):
        msg = f"{where}: expected an image of shape ({height}, {width}, 3), got {arr.shape}"
        raise VideoError(msg)
    if arr.dtype != np.uint8:
        msg = f"{where}: expected uint8 pixels, got {arr.dtype}"
        raise VideoError(msg)
    return np.ascontiguousarray(arr)


class VideoEncoder:
    """Append RGB uint8 frames to one MP4 file; call :meth:`close` at the end."""

    def __init__(
        self, path: str | Path, *, width: int, height: int, fps: int, config: VideoConfig
    ) -> None:
        import av

        self.path = Path(path)
        self.width, self.height, self.fps = width, height, fps
        self.frames = 0
        self.bytes_muxed = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._container: Any = av.open(str(self.path), "w")
            stream: Any = self._container.add_stream(
                config.codec, rate=fps, options=config.options()
            )
            self._stream = stream
            stream.width = width
            stream.height = height
            stream.pix_fmt = config.pix_fmt
        except (av.FFmpegError, ValueError) as err:
            msg = f"{self.path}: cannot open {config.codec} encoder ({width}x{height}): {err}"
            raise VideoError(msg) from err
        self._closed = False

    def _mux(self, packets: Any) -> None:
        for packet in packets:
            self.bytes_muxed += packet.size
            self._container.mux(packet)

    def add(self, image: npt.ArrayLike) -> None:
        """Encode one (H, W, 3) uint8 RGB frame at time ``frames / fps``."""
        import av

        arr = _check_frame(image, self.width, self.height, str(self.path))
        frame = av.VideoFrame.from_ndarray(arr, format="rgb24")
        frame.pts = self.frames
        frame.time_base = Fraction(1, self.fps)
        try:
            self._mux(self._stream.encode(frame))
        except av.FFmpegError as err:
            msg = f"{self.path}: encoding frame {self.frames} failed: {err}"
            raise VideoError(msg) from err
        self.frames += 1

    @property
    def size_in_mb(self) -> float:
        """Bytes written so far (what was muxed, or on disk if larger), in MB."""
        on_disk = self.path.stat().st_size if self.path.exists() else 0
        return max(on_disk, self.bytes_muxed) / (1024 * 1024)

    def close(self) -> None:
        """Flush the encoder and finish the file (idempotent)."""
        import av

        if self._closed:
            return
        self._closed = True
        try:
            if self.frames:
                self._mux(self._stream.encode(None))
            self._container.close()
        except av.FFmpegError as err:
            msg = f"{self.path}: finishing the video failed: {err}"
            raise VideoError(msg) from err

    def abort(self) -> None:
        """Close without caring about errors (the file will be discarded)."""
        if self._closed:
            return
        self._closed = True
        with contextlib.suppress(Exception):
            self._container.close()


def probe_video_info(path: str | Path) -> dict[str, Any]:
    """The ``info`` block lerobot stores for a video feature.

    Keys: video.height, video.width, video.codec, video.pix_fmt,
    video.is_depth_map, video.fps, video.channels, has_audio.
    """
    import av

    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            pix_fmt = stream.pix_fmt or stream.codec_context.pix_fmt
            return {
                "video.height": int(stream.height),
                "video.width": int(stream.width),
                "video.codec": stream.codec.canonical_name,
                "video.pix_fmt": pix_fmt,
                "video.is_depth_map": False,
                "video.fps": int(stream.base_rate) if stream.base_rate else None,
                "video.channels": 1 if pix_fmt and "gray" in pix_fmt else 3,
                "has_audio": len(container.streams.audio) > 0,
            }
    except (av.FFmpegError, IndexError, OSError) as err:
        msg = f"{path}: cannot read video stream info: {err}"
        raise VideoError(msg) from err


def decode_frames(
    path: str | Path, *, from_timestamp: float, num_frames: int, fps: int
) -> npt.NDArray[np.uint8]:
    """Decode ``num_frames`` RGB frames starting at ``from_timestamp`` seconds.

    Seeks to the key frame at or before ``from_timestamp`` and decodes
    forward; a frame belongs to the episode when its time is within half a
    frame period of ``from_timestamp + k / fps``. Returns (T, H, W, 3) uint8.
    """
    import av

    half = 0.5 / fps
    out: list[npt.NDArray[np.uint8]] = []
    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            if from_timestamp > 0 and stream.time_base is not None:
                target = int(max(from_timestamp - half, 0.0) / stream.time_base)
                container.seek(target, stream=stream, backward=True, any_frame=False)
            for frame in container.decode(stream):
                t = frame.time if frame.time is not None else 0.0
                if t < from_timestamp - half:
                    continue
                out.append(np.asarray(frame.to_ndarray(format="rgb24"), dtype=np.uint8))
                if len(out) == num_frames:
                    break
    except FileNotFoundError as err:
        msg = f"{path}: video file not found"
        raise VideoError(msg) from err
    except (av.FFmpegError, OSError, IndexError) as err:
        msg = f"{path}: cannot decode video: {err}"
        raise VideoError(msg) from err
    if len(out) != num_frames:
        msg = (
            f"{path}: expected {num_frames} frames from t={from_timestamp:.4f}s, "
            f"the file has only {len(out)}"
        )
        raise VideoError(msg)
    return np.stack(out)

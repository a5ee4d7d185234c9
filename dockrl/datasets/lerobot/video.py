"""Video encode / decode through PyAV, as lerobot 0.4.4 stores camera streams.

:class:`VideoConfig` holds the encoder settings (lerobot's defaults:
``libsvtav1``, ``yuv420p``, ``g=2``, ``crf=30``, preset 12; ``libx264`` and
``libx265`` are the other options). :class:`VideoEncoder` appends RGB frames to one MP4 file as they
arrive — every episode of a file goes through the same encoder, one after the
other, so the file is the concatenation lerobot makes and an episode starts at
``frames_before / fps`` seconds. :func:`decode_frames` seeks to an episode's
``from_timestamp`` and returns its frames; :func:`probe_video_info` gives the
``info`` block of a video feature in ``info.json``. :class:`PacketMuxer`
writes a recording's own encoded packets into an MP4 without decoding them.
"""

from __future__ import annotations

import contextlib
import os
import queue
import shutil
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from dockrl.datasets.recordings.limits import Limits
from dockrl.errors import VideoError

# SVT-AV1 prints a banner on every encoder open unless told otherwise.
os.environ.setdefault("SVT_LOG", "1")

CODEC_NAMES: dict[str, str] = {"libsvtav1": "av1", "libx264": "h264", "libx265": "hevc"}
#: The encoder that writes each codec (for a camera whose recorded packets are kept).
ENCODER_OF: dict[str, str] = {codec: encoder for encoder, codec in CODEC_NAMES.items()}


@dataclass(frozen=True)
class VideoConfig:
    """Encoder settings for video features.

    >>> VideoConfig().options()
    {'g': '2', 'crf': '30', 'preset': '12'}
    >>> VideoConfig(codec="libx264", preset="ultrafast").options()["preset"]
    'ultrafast'
    >>> VideoConfig(threads=1).options()["svtav1-params"]
    'lp=1'
    """

    codec: str = "libsvtav1"
    pix_fmt: str = "yuv420p"
    g: int | None = 2
    crf: int | None = 30
    preset: int | str | None = 12
    #: encoder threads (SVT-AV1 ``lp``, x264 ``threads``); None = the codec's default
    threads: int | None = None

    def __post_init__(self) -> None:
        if self.codec not in CODEC_NAMES:
            msg = f"video.codec: {self.codec!r} is not one of {sorted(CODEC_NAMES)}"
            raise VideoError(msg)
        if self.threads is not None and (isinstance(self.threads, bool) or self.threads < 1):
            msg = f"video.threads: must be a positive integer, got {self.threads!r}"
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
        if self.threads is not None:
            if self.codec == "libsvtav1":  # FFmpeg's thread_count does not reach SVT-AV1
                out["svtav1-params"] = f"lp={self.threads}"
            else:
                out["threads"] = str(self.threads)
        if self.codec == "libx265":  # x265 prints its settings to stderr at every open
            out["x265-params"] = "log-level=error"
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


#: Frames handed to the encoder thread that it has not taken yet.
ENCODER_QUEUE_FRAMES = 4
_EOS = object()


class VideoEncoder:
    """Append RGB uint8 frames to one MP4 file; call :meth:`close` at the end.

    The frames are encoded by a dedicated thread (PyAV releases the GIL in
    the encoder), fed through a queue of :data:`ENCODER_QUEUE_FRAMES`, so the
    caller's per-frame work overlaps the encoder's. :meth:`add` converts the
    array to a video frame (a copy) before it returns, so the caller may
    reuse its buffer; frames are encoded in the order they were added, so the
    file is the same as with a synchronous encoder. An encoder error is
    raised by the next :meth:`add` or by :meth:`close`.
    """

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
        self._error: VideoError | None = None
        self._discard = threading.Event()
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=ENCODER_QUEUE_FRAMES)
        self._thread = threading.Thread(
            target=self._run, daemon=True, name=f"dockrl-video-{self.path.name}"
        )
        self._thread.start()

    # --- encoder thread -------------------------------------------------------
    def _mux(self, packets: Any) -> None:
        for packet in packets:
            self.bytes_muxed += packet.size
            self._container.mux(packet)

    def _run(self) -> None:
        """Encode queued frames until EOS; after an error, only drain the queue."""
        import av

        encoded = 0
        while True:
            item = self._queue.get()
            try:
                if item is _EOS:
                    if encoded and self._error is None:
                        self._flush(mux=not self._discard.is_set())
                    return
                if self._error is None and not self._discard.is_set():
                    try:
                        self._mux(self._stream.encode(item))
                    except av.FFmpegError as err:
                        msg = f"{self.path}: encoding frame {encoded} failed: {err}"
                        self._error = VideoError(msg)
                    except Exception as err:  # a bug still reaches the caller as one line
                        msg = f"{self.path}: encoding frame {encoded} failed: {err!r}"
                        self._error = VideoError(msg)
                    encoded += 1
            finally:
                self._queue.task_done()

    def _flush(self, *, mux: bool) -> None:
        """Send end-of-stream (SVT-AV1 complains when deinitialised without it)."""
        import av

        try:
            packets = self._stream.encode(None)
            if mux:
                self._mux(packets)
        except av.FFmpegError as err:
            if mux:
                msg = f"{self.path}: finishing the video failed: {err}"
                self._error = VideoError(msg)
        except Exception as err:  # pragma: no cover - a bug, reported as one line
            self._error = VideoError(f"{self.path}: finishing the video failed: {err!r}")

    def _put(self, item: Any) -> None:
        while True:
            if self._error is not None:
                raise self._error
            if not self._thread.is_alive():  # pragma: no cover - the thread only ends at EOS
                msg = f"{self.path}: the encoder thread stopped"
                raise VideoError(msg)
            try:
                self._queue.put(item, timeout=0.1)
                return
            except queue.Full:
                continue

    # --- caller ------------------------------------------------------------------
    def add(self, image: npt.ArrayLike) -> None:
        """Queue one (H, W, 3) uint8 RGB frame, to be shown at ``frames / fps``."""
        import av

        if self._closed:
            msg = f"{self.path}: encoder is closed"
            raise VideoError(msg)
        arr = _check_frame(image, self.width, self.height, str(self.path))
        frame = av.VideoFrame.from_ndarray(arr, format="rgb24")
        frame.pts = self.frames
        frame.time_base = Fraction(1, self.fps)
        self._put(frame)
        self.frames += 1

    def wait(self) -> None:
        """Block until every queued frame went through the encoder (raises its error)."""
        if not self._closed:
            self._queue.join()
        if self._error is not None:
            raise self._error

    @property
    def size_in_mb(self) -> float:
        """Bytes written so far (what was muxed, or on disk if larger), in MB.

        Waits for the queued frames first; packets still inside the codec
        (its look-ahead) are not counted, as with a synchronous encoder.
        """
        self.wait()
        on_disk = self.path.stat().st_size if self.path.exists() else 0
        return max(on_disk, self.bytes_muxed) / (1024 * 1024)

    def close(self) -> None:
        """Flush the encoder and finish the file (idempotent)."""
        import av

        if self._closed:
            return
        self._closed = True
        self._queue.put(_EOS)
        self._thread.join()
        if self._error is not None:
            with contextlib.suppress(Exception):
                self._container.close()
            raise self._error
        try:
            self._container.close()
        except av.FFmpegError as err:
            msg = f"{self.path}: finishing the video failed: {err}"
            raise VideoError(msg) from err

    def abort(self) -> None:
        """Stop without caring about errors (the file will be discarded).

        Queued frames are dropped; the codec still gets its end-of-stream so
        the encoder shuts down cleanly, and the thread is joined.
        """
        if self._closed:
            return
        self._closed = True
        self._discard.set()
        with contextlib.suppress(Exception):
            while True:  # make room for EOS without blocking on a full queue
                self._queue.get_nowait()
                self._queue.task_done()
        self._queue.put(_EOS)
        self._thread.join(timeout=30)
        with contextlib.suppress(Exception):
            self._container.close()


class PacketMuxer:
    """Write already-encoded packets (one frame each, in order) into one MP4, no decoding.

    The packets of a camera that recorded compressed video (H.264 / H.265
    Annex B, AV1 OBUs) are remuxed as they are: packet *i* is shown at
    ``i / fps`` (decode order is display order: no B-frames). The first packet
    must be a keyframe. FFmpeg's MP4 muxer builds the codec record (avcC /
    hvcC / av1C) from the first packet's parameter sets.
    """

    def __init__(self, path: str | Path, *, codec: str, width: int, height: int, fps: int) -> None:
        import av

        self.path = Path(path)
        self.fps = fps
        self.frames = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._container: Any = av.open(str(self.path), "w", format="mp4")
            stream: Any = self._container.add_stream(codec, rate=fps)
            stream.width, stream.height = width, height
            stream.pix_fmt = "yuv420p"
            self._stream = stream
        except (av.FFmpegError, ValueError) as err:
            msg = f"{self.path}: cannot open an MP4 for {codec} packets: {err}"
            raise VideoError(msg) from err

    def add(self, data: bytes, *, keyframe: bool) -> None:
        """Mux one packet as the next frame."""
        import av

        if self.frames == 0 and not keyframe:
            msg = f"{self.path}: the first packet is not a keyframe"
            raise VideoError(msg)
        packet = av.Packet(data)
        packet.stream = self._stream
        packet.pts = packet.dts = self.frames
        packet.time_base = Fraction(1, self.fps)
        packet.is_keyframe = keyframe
        try:
            self._container.mux(packet)
        except (av.FFmpegError, ValueError) as err:
            msg = f"{self.path}: muxing packet {self.frames} failed: {err}"
            raise VideoError(msg) from err
        self.frames += 1

    def close(self) -> None:
        """Finish the file."""
        import av

        try:
            self._container.close()
        except av.FFmpegError as err:
            msg = f"{self.path}: finishing the video failed: {err}"
            raise VideoError(msg) from err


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


def _cap_pixels(path: str | Path, context: Any) -> None:
    """VideoError when a stream's header declares more pixels per frame than the cap
    (before any frame is decoded); FFmpeg also refuses a larger frame (``max_pixels``)."""
    cap = Limits().max_image_pixels
    width, height = int(context.width or 0), int(context.height or 0)
    if width * height > cap:
        msg = (
            f"{path}: video frames of {width}x{height} pixels ({width * height / 1e6:.1f}"
            f" megapixels) are over the limit of {cap / 1e6:g} (not decoded)"
        )
        raise VideoError(msg)
    context.options = {**context.options, "max_pixels": str(cap)}


def iter_frames(
    path: str | Path, *, from_timestamp: float, num_frames: int, fps: int
) -> Iterator[npt.NDArray[np.uint8]]:
    """Yield ``num_frames`` RGB frames starting at ``from_timestamp`` seconds, one at a time.

    Seeks to the key frame at or before ``from_timestamp`` and decodes
    forward; a frame belongs to the episode when its time is within half a
    frame period of ``from_timestamp + k / fps``. Memory holds one frame (and
    the decoder's own buffers), whatever the episode's length; a short file
    raises :class:`~dockrl.errors.VideoError` after the frames it has.
    """
    import av

    half = 0.5 / fps
    got = 0
    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            _cap_pixels(path, stream.codec_context)
            if from_timestamp > 0 and stream.time_base is not None:
                target = int(max(from_timestamp - half, 0.0) / stream.time_base)
                container.seek(target, stream=stream, backward=True, any_frame=False)
            if num_frames > 0:
                for frame in container.decode(stream):
                    t = frame.time if frame.time is not None else 0.0
                    if t < from_timestamp - half:
                        continue
                    yield np.asarray(frame.to_ndarray(format="rgb24"), dtype=np.uint8)
                    got += 1
                    if got == num_frames:
                        break
    except FileNotFoundError as err:
        msg = f"{path}: video file not found"
        raise VideoError(msg) from err
    except (av.FFmpegError, OSError, IndexError) as err:
        msg = f"{path}: cannot decode video: {err}"
        raise VideoError(msg) from err
    if got != num_frames:
        msg = (
            f"{path}: expected {num_frames} frames from t={from_timestamp:.4f}s, "
            f"the file has only {got}"
        )
        raise VideoError(msg)


def decode_frames(
    path: str | Path, *, from_timestamp: float, num_frames: int, fps: int
) -> npt.NDArray[np.uint8]:
    """All frames of :func:`iter_frames` stacked: (T, H, W, 3) uint8."""
    frames = list(iter_frames(path, from_timestamp=from_timestamp, num_frames=num_frames, fps=fps))
    return np.stack(frames)


def link_or_copy(src: str | Path, dst: str | Path) -> bool:
    """Hard-link ``src`` at ``dst`` (byte-identical, no space); copy where links fail.

    Returns True when linked. Links fail across file systems, on file systems
    without them and at the link-count limit; then the bytes are copied.
    """
    source, target = Path(src), Path(dst)
    target.parent.mkdir(parents=True, exist_ok=True)
    if not source.is_file():
        msg = f"{source}: video file not found"
        raise VideoError(msg)
    try:
        os.link(source, target)
        return True
    except OSError:
        pass
    try:
        shutil.copyfile(source, target)
    except OSError as err:
        msg = f"{target}: cannot copy {source}: {err}"
        raise VideoError(msg) from err
    return False

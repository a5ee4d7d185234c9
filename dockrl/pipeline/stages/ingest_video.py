"""Cameras that recorded compressed video: their packets kept as they are (passthrough).

A camera topic of ``foxglove.CompressedVideo`` (H.264, H.265, AV1) is not
decoded and re-encoded when the recording's packets *are* the episode's
frames: each frame's packet is the one right after the previous frame's
(nothing dropped or repeated; the camera clocks the frames), and the
episode starts on a keyframe. Then the packets are remuxed into the
episode's own MP4 (:class:`~dockrl.datasets.lerobot.video.PacketMuxer`) and
the writer adopts it; the pixel statistics come from the episode's keyframes
(decoded on their own; a keyframe needs no other packet), so a
passthrough episode's image statistics are a sample, as LeRobot's own are.

Where passthrough cannot apply, the camera is decoded from its last
keyframe (:class:`Tracks`, on the reading side, keeps the packets since
then) and its frames re-encoded with the encoder of the recorded codec
(``libx264`` for H.264, ...), so one dataset keeps one codec per camera; the
frames of the episode already remuxed are decoded back from the MP4 and
encoded (:class:`Remuxes`, on the writing side). The reason goes to the
ingest report (``video``) and one ``warning:`` line. Frames before the
recording's first keyframe cannot be decoded by anyone: they are dropped
(``undecodable:<topic>``), as are, after a switch, the frames up to the next
keyframe when the packets since the last one exceeded :data:`MAX_GOP_BYTES`
(they are not held: memory stays bounded whatever the GOP).
"""

from __future__ import annotations

import shutil
from collections import OrderedDict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.datasets.lerobot.stats import ImageHistogram
from dockrl.datasets.recordings.model import Recording, SourceMessage
from dockrl.datasets.recordings.topic_map import CameraSource, TopicMap
from dockrl.datasets.recordings.video_packets import (
    PacketDecoder,
    VideoPacket,
    is_video_channel,
    video_packet,
)
from dockrl.errors import EncodingError

#: Bytes of packets kept since the last keyframe, so that a switch to decoding can
#: start there; past it the packets are let go and, after a switch, frames up to the
#: next keyframe cannot be decoded (memory stays bounded whatever the GOP).
MAX_GOP_BYTES = 64 * 1024 * 1024
#: Recent packets remembered per topic (the sync refers to a frame's packet late).
_WINDOW = 64

#: A frame dict's entry naming its passthrough cameras' codecs (taken out before writing).
CODECS_KEY = "_video_codecs"

Image = NDArray[np.uint8]
#: a camera's value in a frame: its packet (passthrough), its image, or None (undecodable)
CameraValue = VideoPacket | Image | None


@dataclass
class _Track:
    """One compressed-video camera of one recording, on the reading side."""

    cam: CameraSource
    passthrough: bool
    seq: int = 0
    window: OrderedDict[int, tuple[int, VideoPacket]] = field(default_factory=OrderedDict)
    gop: list[tuple[int, VideoPacket]] = field(default_factory=list)
    gop_bytes: int = 0
    #: the packets since the last keyframe are all held (a decoder could start there)
    gop_whole: bool = False
    #: the decoder has had every packet since a keyframe (its output is valid)
    decodable: bool = False
    decoder: PacketDecoder | None = None
    decoded: OrderedDict[int, Image] = field(default_factory=OrderedDict)
    last_seq: int | None = None
    reason: str | None = None
    passthrough_frames: int = 0
    decoded_frames: int = 0

    def observe(self, msg: SourceMessage) -> None:
        packet = video_packet(msg)
        self.seq += 1
        self.window[id(msg)] = (self.seq, packet)
        while len(self.window) > _WINDOW:
            self.window.popitem(last=False)
        if packet.keyframe:
            self.gop, self.gop_bytes, self.gop_whole = [], 0, True
        if self.decoder is not None:
            self._decode(self.seq, packet)
        elif self.gop_whole:
            self.gop.append((self.seq, packet))
            self.gop_bytes += len(packet.data)
            if self.gop_bytes > MAX_GOP_BYTES:
                self.gop, self.gop_bytes, self.gop_whole = [], 0, False

    def _decode(self, seq: int, packet: VideoPacket) -> None:
        if self.decoder is None:
            return
        self.decodable = self.decodable or packet.keyframe
        if not self.decodable:
            return  # no keyframe before it that the decoder saw: nothing can decode it
        for image in self.decoder.decode(packet):
            self.decoded[seq] = image
        while len(self.decoded) > _WINDOW:
            self.decoded.popitem(last=False)

    def switch(self, reason: str, where: str) -> None:
        """Decode from the last keyframe on (the rest of the recording is re-encoded)."""
        self.reason = reason
        codec = next(iter(self.window.values()))[1].codec
        self.decoder = PacketDecoder(codec, where)
        for seq, packet in self.gop:
            self._decode(seq, packet)
        self.gop = []

    def value(self, msg: SourceMessage, start: bool, where: str) -> CameraValue:
        hit = self.window.get(id(msg))
        if hit is None:  # pragma: no cover - the sync refers only to recent messages
            raise EncodingError(f"{where}: a frame refers to a packet no longer held")
        seq, packet = hit
        if self.decoder is None:
            reason = self._why_not(seq, packet, start)
            if reason is None:
                self.last_seq = seq
                self.passthrough_frames += 1
                return packet
            self.switch(reason, where)
        image = self.decoded.get(seq)
        if image is not None:
            self.decoded_frames += 1
        return image

    def _why_not(self, seq: int, packet: VideoPacket, start: bool) -> str | None:
        if not self.passthrough:
            return "passthrough = false in the topic map"
        if start:
            return None if packet.keyframe else "an episode starts between keyframes"
        if self.last_seq is not None and seq == self.last_seq + 1:
            return None
        return "frames are not the recording's packets one to one (a frame dropped or repeated)"

    def report(self) -> dict[str, Any]:
        return {
            "packets": self.seq,
            "passthrough_frames": self.passthrough_frames,
            "decoded_frames": self.decoded_frames,
            "reencoded_because": self.reason,
        }


class Tracks:
    """The compressed-video cameras of one recording (reading side)."""

    def __init__(self, src: Recording, tmap: TopicMap) -> None:
        self.path = str(src.path)
        self.by_topic: dict[str, _Track] = {}
        for cam in tmap.cameras:
            info = src.channels.get(cam.topic)
            if info is not None and is_video_channel(info.schema_name):
                self.by_topic[cam.topic] = _Track(cam, cam.passthrough)
        self.by_name = {t.cam.name: t for t in self.by_topic.values()}
        self.start = True

    def observe(self, messages: Iterable[SourceMessage]) -> Iterator[SourceMessage]:
        """The messages unchanged; every packet of a video topic seen in order."""
        for msg in messages:
            track = self.by_topic.get(msg.topic)
            if track is not None:
                track.observe(msg)
            yield msg

    def value(self, name: str, msg: SourceMessage) -> CameraValue:
        """A frame's value of camera ``name``: its packet, its decoded image, or None."""
        where = f"{self.path}: topic {msg.topic}"
        return self.by_name[name].value(msg, self.start, where)

    def codecs(self) -> dict[str, str]:
        """Camera key -> recorded codec, for the cameras that keep it (passthrough on)."""
        out = {}
        for track in self.by_topic.values():
            if track.passthrough and track.window:
                out[track.cam.key] = next(iter(track.window.values()))[1].codec
        return out

    def report(self) -> dict[str, Any]:
        return {topic: t.report() for topic, t in self.by_topic.items()}

    def warnings(self) -> list[str]:
        return [
            f"{topic}: compressed video re-encoded ({t.reason})"
            for topic, t in self.by_topic.items()
            if t.reason is not None and t.passthrough
        ]


class _Remux:
    """One camera's passthrough segment of the current episode (writing side)."""

    def __init__(self, path: Path, first: VideoPacket, fps: int, where: str) -> None:
        from dockrl.datasets.lerobot.video import PacketMuxer

        self.path = path
        self.fps = fps
        self.codec = first.codec
        self.keys = PacketDecoder(first.codec, where)  # keyframes only: each decodes alone
        self.hist = ImageHistogram()
        image = self._keyframe(first)
        self.shape = image.shape
        self.mux = PacketMuxer(
            path, codec=first.codec, width=image.shape[1], height=image.shape[0], fps=fps
        )
        self.mux.add(first.data, keyframe=True)

    def _keyframe(self, packet: VideoPacket) -> Image:
        images = self.keys.decode(packet)
        if not images:
            msg = f"{self.path}: keyframe at log_time {packet.log_time} gave no image"
            raise EncodingError(msg)
        self.hist.add(images[-1])
        return images[-1]

    def add(self, packet: VideoPacket) -> None:
        if packet.keyframe:
            self._keyframe(packet)
        self.mux.add(packet.data, keyframe=packet.keyframe)

    def frames(self) -> Iterator[Image]:
        """Its frames so far, decoded back (for a switch to re-encoding mid-episode)."""
        from dockrl.datasets.lerobot.video import iter_frames

        self.mux.close()
        yield from iter_frames(
            self.path, from_timestamp=0.0, num_frames=self.mux.frames, fps=self.fps
        )


class Remuxes:
    """The passthrough segments of the episode being written (writing side)."""

    def __init__(self, tmap: TopicMap, out: Path) -> None:
        from dockrl.io.temporaries import make_temp_dir

        self.tmap = tmap
        self.out = out
        self._tmp: Path | None = None
        self._make = make_temp_dir
        self.active: dict[str, _Remux] = {}
        self.segments = 0
        #: camera key -> the codec its recording holds (passthrough cameras)
        self.codecs: dict[str, str] = {}

    def _dir(self) -> Path:
        if self._tmp is None:
            self._tmp = self._make(self.out.parent, f"{self.out.name}.remux")
        return self._tmp

    def shapes(self, frame: dict[str, Any]) -> dict[str, tuple[int, ...]]:
        """Each camera's image shape in ``frame`` (a packet's: its keyframe's)."""
        out = {}
        for cam in self.tmap.cameras:
            value = frame[cam.key]
            if isinstance(value, VideoPacket):
                remux = self.active.get(cam.key)
                out[cam.key] = tuple(remux.shape) if remux is not None else ()
            elif value is not None:
                out[cam.key] = tuple(value.shape)
        return out

    def take(self, frame: dict[str, Any], writer: Any, where: str) -> dict[str, Any]:
        """The frame for the writer: packets muxed (the value None), a switch handled."""
        out = dict(frame)
        self.codecs.update(out.pop(CODECS_KEY, {}))
        for cam in self.tmap.cameras:
            value = frame[cam.key]
            remux = self.active.get(cam.key)
            if isinstance(value, VideoPacket):
                if remux is None:
                    self.segments += 1
                    path = self._dir() / f"{cam.name}-{self.segments:06d}.mp4"
                    self.active[cam.key] = _Remux(path, value, self.tmap.fps, where)
                else:
                    remux.add(value)
                out[cam.key] = None
            elif remux is not None:  # passthrough stopped mid-episode: encode what it held
                writer.fill_video(cam.key, remux.frames())
                del self.active[cam.key]
        return out

    def camera_video(self, base: Any, presets: dict[str, Any]) -> dict[str, Any]:
        """Camera key -> the encoder settings of its recorded codec (one codec per camera)."""
        from dataclasses import replace

        from dockrl.datasets.lerobot.video import ENCODER_OF

        out = {}
        for key, codec in self.codecs.items():
            encoder = ENCODER_OF.get(codec)
            if encoder is not None:
                out[key] = replace(base, codec=encoder, preset=presets[encoder])
        return out

    def episode_videos(self, n: int) -> dict[str, tuple[Any, ImageHistogram]]:
        """Close the episode's segments: the writer's ``save_episode(videos=...)``."""
        from dockrl.datasets.lerobot._video_files import SourceVideo

        videos = {}
        for key, remux in self.active.items():
            remux.mux.close()
            videos[key] = (SourceVideo(remux.path, 0.0, n / self.tmap.fps), remux.hist)
        self.active = {}
        return videos

    def close(self) -> None:
        """Remove the segments (the writer has linked or copied what it adopted)."""
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None


def frame_shapes(frame: dict[str, Any], tmap: TopicMap, where: str) -> dict[str, tuple[int, ...]]:
    """Each camera's image shape in a frame (a packet's decoded on its own: a keyframe)."""
    out = {}
    for cam in tmap.cameras:
        value = frame[cam.key]
        if isinstance(value, VideoPacket):
            images = PacketDecoder(value.codec, where).decode(value)
            out[cam.key] = tuple(images[-1].shape) if images else ()
        else:
            out[cam.key] = tuple(value.shape)
    return out

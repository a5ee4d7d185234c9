"""Compressed video in recordings: ``foxglove.CompressedVideo`` packets, read as packets.

A camera topic of ``foxglove.CompressedVideo`` (protobuf, JSON) or
``foxglove_msgs/msg/CompressedVideo`` (ROS 2) carries one encoded frame per
message (``format`` ``h264`` / ``h265`` Annex B, or ``av1`` low-overhead OBUs;
``data`` the bytes). :func:`is_video_channel` tells such a channel from its
schema name; :func:`video_packet` reads a message as a :class:`VideoPacket`
(its bytes, the codec, and whether it is a keyframe: an IDR NAL unit for
H.264, an IRAP one for H.265, a sequence header OBU for AV1 - what an encoder
writes at every random-access point). :class:`PacketDecoder` decodes a
topic's packets in order into RGB frames (a video decoder has state: it must
see every packet since the last keyframe).

>>> is_keyframe(bytes.fromhex("0000000167") + b"..." + bytes.fromhex("0000000165"), "h264")
True
>>> is_keyframe(bytes.fromhex("0000000141"), "h264")
False
>>> is_keyframe(bytes.fromhex("00000001" "2601"), "h265")
True
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.datasets.recordings.limits import Limits
from dockrl.datasets.recordings.messages import get_bytes, get_field
from dockrl.datasets.recordings.model import SourceMessage
from dockrl.errors import EncodingError

#: Schema names of the compressed-video message types.
VIDEO_SCHEMAS = frozenset(
    {
        "foxglove.CompressedVideo",
        "foxglove_msgs/msg/CompressedVideo",
        "foxglove_msgs/CompressedVideo",
    }
)
#: ``format`` value -> the FFmpeg codec of the packets.
VIDEO_CODECS: dict[str, str] = {"h264": "h264", "h265": "hevc", "hevc": "hevc", "av1": "av1"}

#: FFmpeg codec -> the decoder dockrl opens and its options.
_DECODERS: dict[str, tuple[str, dict[str, str]]] = {"av1": ("libdav1d", {"max_frame_delay": "1"})}

__all__ = ["VIDEO_CODECS", "PacketDecoder", "VideoPacket", "is_keyframe", "video_packet"]


@dataclass(frozen=True)
class VideoPacket:
    """One encoded frame of a compressed-video topic."""

    data: bytes
    codec: str  # FFmpeg's name: h264, hevc, av1
    keyframe: bool
    log_time: int


def is_video_channel(schema_name: str) -> bool:
    """Whether a channel of this schema carries compressed video packets."""
    return schema_name in VIDEO_SCHEMAS


def _nal_types(data: bytes, codec: str) -> list[int]:
    """The NAL unit types of an Annex B byte stream."""
    types = []
    i = data.find(b"\x00\x00\x01")
    while i >= 0 and i + 3 < len(data):
        header = data[i + 3]
        types.append(header & 0x1F if codec == "h264" else (header >> 1) & 0x3F)
        i = data.find(b"\x00\x00\x01", i + 3)
    return types


def _obu_types(data: bytes) -> list[int]:
    """The OBU types of an AV1 low-overhead bitstream (each OBU with its size field)."""
    types, i = [], 0
    while i < len(data):
        header = data[i]
        types.append((header >> 3) & 0x0F)
        i += 2 if header & 0x04 else 1  # the extension byte
        if not header & 0x02:  # no size field: the OBU runs to the end
            break
        size = shift = 0
        while i < len(data):
            byte = data[i]
            i += 1
            size |= (byte & 0x7F) << shift
            shift += 7
            if not byte & 0x80:
                break
        i += size
    return types


def is_keyframe(data: bytes, fmt: str) -> bool:
    """Whether a packet starts a random-access point (decodable without earlier packets)."""
    codec = VIDEO_CODECS.get(fmt.lower())
    if codec == "h264":
        return 5 in _nal_types(data, codec)
    if codec == "hevc":
        return any(16 <= t <= 21 for t in _nal_types(data, codec))
    if codec == "av1":
        return 1 in _obu_types(data)
    msg = f"video format {fmt!r} (supported: {sorted(VIDEO_CODECS)})"
    raise EncodingError(msg)


def video_packet(message: SourceMessage) -> VideoPacket:
    """A compressed-video message as a :class:`VideoPacket`, or one-line EncodingError."""
    where = f"{message.path}: topic {message.topic}: log_time {message.log_time}"
    msg = message.decode()
    try:
        fmt = str(get_field(msg, "format")).lower()
        data = get_bytes(get_field(msg, "data"))
        codec = VIDEO_CODECS.get(fmt)
        if codec is None:
            text = f"video format {fmt!r} (supported: {sorted(VIDEO_CODECS)})"
            raise EncodingError(text)
        return VideoPacket(data, codec, is_keyframe(data, fmt), message.log_time)
    except (EncodingError, ValueError, TypeError, KeyError) as err:
        text = f"{where}: {err}"
        raise EncodingError(text) from err


class PacketDecoder:
    """Decode one topic's packets, in order, into RGB uint8 frames."""

    def __init__(self, codec: str, where: str, max_pixels: int | None = None) -> None:
        import av

        self.where = where
        try:
            # dav1d would hold frames back to decode in parallel: one packet, one frame
            name, options = _DECODERS.get(codec, (codec, {}))
            self.context: Any = av.CodecContext.create(name, "r")
            # FFmpeg refuses a frame over the pixel cap before allocating it
            cap = max_pixels or Limits().max_image_pixels
            self.context.options = {**options, "max_pixels": str(cap)}
        except (av.FFmpegError, ValueError) as err:
            msg = f"{where}: no {codec} decoder: {err}"
            raise EncodingError(msg) from err

    def decode(self, packet: VideoPacket) -> list[NDArray[np.uint8]]:
        """The frames this packet completes (zero or one for a stream without B-frames)."""
        import av

        try:
            frames = self.context.decode(av.Packet(packet.data))
        except (av.FFmpegError, ValueError) as err:
            msg = (
                f"{self.where}: log_time {packet.log_time}: "
                f"cannot decode the {packet.codec} packet: {err}"
            )
            raise EncodingError(msg) from err
        return [np.asarray(f.to_ndarray(format="rgb24"), dtype=np.uint8) for f in frames]

"""Build MCAP fixtures with the official writers (ROS 2, protobuf, JSON).

A recording is a list of :class:`Msg` (topic, log time, kind, payload);
``docking_messages`` makes the usual tele-operation scenario and the
``write_*`` functions serialize a list with one of the official writers.
Kinds: ``state`` (dict of floats), ``action`` (str label), ``bool``,
``float``, ``image`` (RGB uint8 array, written raw) and ``jpeg`` / ``png``
(compressed), ``vector`` (list of floats), ``h264`` / ``h265`` / ``av1`` (one
compressed-video packet, ``foxglove.CompressedVideo``; :func:`as_video` turns a
recording's camera images into them), and for JSON only ``dict`` (the payload as
given).
"""

from __future__ import annotations

import base64
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

T0 = 1_767_225_600 * 1_000_000_000
MS = 1_000_000
STATE_NAMES = ("d", "phi", "alpha")
ACTIONS = ("F", "B", "L", "R", "TL", "TR")

TOPICS = {
    "state": "/perception/state",
    "action": "/teleop/action",
    "image": "/camera/head/image_raw",
    "docked": "/docked",
    "reward": "/reward",
    "episode": "/episode",
    "vector": "/state_vec",
}


@dataclass(frozen=True)
class Camera:
    """A further camera of ``docking_messages``: ``/camera/<name>/image_raw``, an
    image of ``size`` (h, w) every ``every`` steps, written as ``kind``."""

    name: str
    size: tuple[int, int]
    every: int = 1
    kind: str = "image"

    @property
    def topic(self) -> str:
        return f"/camera/{self.name}/image_raw"


#: The second camera of the multi-camera tests: 32x40 JPEG at half the step rate.
WRIST = Camera("wrist", (32, 40), every=2, kind="jpeg")


@dataclass(frozen=True)
class Msg:
    topic: str
    log_time: int
    kind: str
    value: Any


def frame_image(k: int, h: int = 16, w: int = 24) -> np.ndarray:
    """A deterministic RGB test image for step k (distinct colour per channel)."""
    img = np.zeros((h, w, 3), dtype=np.uint8)
    img[..., 0] = (10 * k) % 256
    img[..., 1] = np.arange(w, dtype=np.uint8)[None, :] * 5
    img[..., 2] = 200
    return img


def docking_messages(
    steps: int = 5,
    *,
    period_ns: int = 100 * MS,
    start: int = T0,
    camera: tuple[int, int] | None = (16, 24),
    image_kind: str = "image",
    state: Callable[[int], Sequence[float]] | None = None,
    actions: Callable[[int], str] | None = None,
    docked: bool | None = True,
    reward: bool = False,
    markers: Sequence[int] = (),
    cameras: Sequence[Camera] = (),
) -> list[Msg]:
    """One tele-operation recording: per step image < state < action < docked.

    Step k at ``start + k * period``: image at +0, state at +1 ms, action at
    +2 ms, docked (False until the last step) at +3 ms, reward at +3 ms.
    ``markers``: steps before which an ``/episode`` marker is written.
    ``cameras``: further cameras, each ``frame_image(k, *size)`` at +0 of every
    ``every``-th step (after the head camera's image).
    """
    state = state or (lambda k: (100.0 - 10 * k, 0.1 * k, -0.05 * k))
    actions = actions or (lambda k: ACTIONS[k % len(ACTIONS)])
    out: list[Msg] = []
    for k in range(steps):
        t = start + k * period_ns
        if k in markers:
            out.append(Msg(TOPICS["episode"], t, "string", f"ep{k}"))
        if camera is not None:
            out.append(Msg(TOPICS["image"], t, image_kind, frame_image(k, *camera)))
        for cam in cameras:
            if k % cam.every == 0:
                out.append(Msg(cam.topic, t, cam.kind, frame_image(k, *cam.size)))
        values = state(k)
        out.append(
            Msg(TOPICS["state"], t + MS, "state", dict(zip(STATE_NAMES, values, strict=True)))
        )
        out.append(Msg(TOPICS["action"], t + 2 * MS, "action", actions(k)))
        if docked is not None:
            out.append(Msg(TOPICS["docked"], t + 3 * MS, "bool", docked and k == steps - 1))
        if reward:
            out.append(Msg(TOPICS["reward"], t + 3 * MS, "float", 0.5 * k))
    return out


# --- ROS 2 ------------------------------------------------------------------
_SEP = "=" * 80
_TIME = "int32 sec\nuint32 nanosec\n"
_HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
_DEPS = f"{_SEP}\nMSG: std_msgs/Header\n{_HEADER}{_SEP}\nMSG: builtin_interfaces/Time\n{_TIME}"
ROS2_DEFS = {
    "state": (
        "dockrl_msgs/msg/State",
        "std_msgs/Header header\n" + "".join(f"float64 {n}\n" for n in STATE_NAMES) + _DEPS,
    ),
    "action": ("std_msgs/msg/String", "string data\n"),
    "string": ("std_msgs/msg/String", "string data\n"),
    "bool": ("std_msgs/msg/Bool", "bool data\n"),
    "float": ("std_msgs/msg/Float32", "float32 data\n"),
    "vector": ("std_msgs/msg/Float64MultiArrayLite", "float64[] data\n"),
    "image": (
        "sensor_msgs/msg/Image",
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
        "uint8 is_bigendian\nuint32 step\nuint8[] data\n" + _DEPS,
    ),
    "jpeg": (
        "sensor_msgs/msg/CompressedImage",
        "std_msgs/Header header\nstring format\nuint8[] data\n" + _DEPS,
    ),
}
ROS2_DEFS["png"] = ROS2_DEFS["jpeg"]
VIDEO_KINDS = ("h264", "h265", "av1")
for _kind in VIDEO_KINDS:
    ROS2_DEFS[_kind] = (
        "foxglove_msgs/msg/CompressedVideo",
        "builtin_interfaces/Time timestamp\nstring frame_id\nuint8[] data\nstring format\n"
        + f"{_SEP}\nMSG: builtin_interfaces/Time\n{_TIME}",
    )


#: codec kind -> (PyAV encoder, its options): no B-frames, a keyframe every ``gop``.
_ENCODERS = {
    "h264": ("libx264", {"preset": "ultrafast", "bf": "0", "tune": "zerolatency"}),
    "h265": ("libx265", {"preset": "ultrafast", "x265-params": "bframes=0:log-level=error"}),
    "av1": ("libsvtav1", {"preset": "12"}),
}


def encode_packets(images: Sequence[np.ndarray], kind: str = "h264", gop: int = 5) -> list[bytes]:
    """The images as compressed-video packets (one per image, a keyframe every ``gop``)."""
    from fractions import Fraction

    import av

    name, options = _ENCODERS[kind]
    h, w = images[0].shape[:2]
    enc = av.CodecContext.create(name, "w")
    enc.width, enc.height, enc.pix_fmt = w, h, "yuv420p"
    enc.time_base, enc.framerate = Fraction(1, 10), 10
    enc.options = {**options, "g": str(gop)}
    packets: list[bytes] = []
    for i, img in enumerate(images):
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")
        frame = frame.reformat(format="yuv420p")
        frame.pts = i
        packets += [bytes(p) for p in enc.encode(frame)]
    packets += [bytes(p) for p in enc.encode(None)]
    assert len(packets) == len(images), (len(packets), len(images))
    return packets


def as_video(
    messages: Sequence[Msg], kind: str = "h264", *, gop: int = 5, topic: str = TOPICS["image"]
) -> list[Msg]:
    """The recording with ``topic``'s images replaced by compressed-video packets."""
    images = [m.value for m in messages if m.topic == topic]
    packets = iter(encode_packets(images, kind, gop))
    return [
        Msg(m.topic, m.log_time, kind, next(packets)) if m.topic == topic else m for m in messages
    ]


ROS2_DEFS["bgr8"] = ROS2_DEFS["mono8"] = ROS2_DEFS["image"]


def _stamp(t: int) -> dict[str, int]:
    return {"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000}


def _compress(img: np.ndarray, ext: str) -> bytes:
    ok, buf = cv2.imencode(f".{ext}", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    assert ok
    return bytes(buf.tobytes())


def _raw_fields(kind: str, img: np.ndarray) -> dict[str, Any]:
    h, w, _ = img.shape
    if kind == "bgr8":
        return {
            "height": h,
            "width": w,
            "encoding": "bgr8",
            "step": 3 * w,
            "data": img[..., ::-1].tobytes(),
        }
    if kind == "mono8":
        gray = img[..., 0]
        return {"height": h, "width": w, "encoding": "mono8", "step": w, "data": gray.tobytes()}
    return {"height": h, "width": w, "encoding": "rgb8", "step": 3 * w, "data": img.tobytes()}


def _ros2_payload(m: Msg) -> dict[str, Any]:
    header = {"stamp": _stamp(m.log_time), "frame_id": "cam"}
    if m.kind == "state":
        return {"header": header, **{k: float(v) for k, v in m.value.items()}}
    if m.kind in ("image", "bgr8", "mono8"):
        return {"header": header, "is_bigendian": 0, **_raw_fields(m.kind, m.value)}
    if m.kind in ("jpeg", "png"):
        return {"header": header, "format": m.kind, "data": _compress(m.value, m.kind)}
    if m.kind in VIDEO_KINDS:
        return {
            "timestamp": _stamp(m.log_time),
            "frame_id": "cam",
            "data": m.value,
            "format": m.kind,
        }
    if m.kind == "vector":
        return {"data": [float(v) for v in m.value]}
    return {"data": m.value}


def write_ros2(
    path: Path, messages: Sequence[Msg], *, indexed: bool = True, **writer_kw: Any
) -> Path:
    """Write with mcap-ros2-support's Writer (``indexed=False``: no chunks, no index)."""
    import io

    from mcap.writer import IndexType
    from mcap.writer import Writer as McapWriter
    from mcap_ros2.writer import Writer

    with path.open("wb") as f:
        writer = Writer(f if indexed else io.BytesIO(), **writer_kw)
        if not indexed:  # the same encoders over a linear, unindexed file
            writer._writer = McapWriter(f, use_chunking=False, index_types=IndexType.NONE)
            writer._writer.start(profile="ros2")
        schemas: dict[str, Any] = {}
        for m in messages:
            name, text = ROS2_DEFS[m.kind]
            if name not in schemas:
                schemas[name] = writer.register_msgdef(name, text)
            writer.write_message(m.topic, schemas[name], _ros2_payload(m), log_time=m.log_time)
        writer.finish()
    return path


# --- protobuf ---------------------------------------------------------------
def _proto_payload(m: Msg) -> Any:
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
    from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
    from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
    from google.protobuf import wrappers_pb2

    if m.kind == "state":  # d, phi, alpha -> x, y, z
        x, y, z = (float(v) for v in m.value.values())
        return Vector3(x=x, y=y, z=z)
    if m.kind in ("image", "bgr8", "mono8"):
        return RawImage(**_raw_fields(m.kind, m.value))
    if m.kind in ("jpeg", "png"):
        return CompressedImage(format=m.kind, data=_compress(m.value, m.kind))
    if m.kind in VIDEO_KINDS:
        from foxglove_schemas_protobuf.CompressedVideo_pb2 import CompressedVideo

        return CompressedVideo(format=m.kind, data=m.value)
    if m.kind in ("action", "string"):
        return wrappers_pb2.StringValue(value=m.value)
    if m.kind == "bool":
        return wrappers_pb2.BoolValue(value=m.value)
    if m.kind == "float":
        return wrappers_pb2.FloatValue(value=m.value)
    raise ValueError(m.kind)


def write_protobuf(path: Path, messages: Sequence[Msg]) -> Path:
    """Write with mcap-protobuf-support's Writer (foxglove + wrapper schemas)."""
    from mcap_protobuf.writer import Writer

    with path.open("wb") as f, Writer(f) as writer:
        for m in messages:
            writer.write_message(
                m.topic, _proto_payload(m), log_time=m.log_time, publish_time=m.log_time
            )
    return path


# --- JSON -------------------------------------------------------------------
def _json_payload(m: Msg) -> dict[str, Any]:
    if m.kind == "dict":  # a payload given as is
        return dict(m.value)
    if m.kind == "state":
        return {k: float(v) for k, v in m.value.items()}
    if m.kind in ("image", "bgr8", "mono8"):
        fields = _raw_fields(m.kind, m.value)
        return {**fields, "data": base64.b64encode(fields["data"]).decode()}
    if m.kind in ("jpeg", "png"):
        return {"format": m.kind, "data": base64.b64encode(_compress(m.value, m.kind)).decode()}
    if m.kind in VIDEO_KINDS:
        return {"format": m.kind, "data": base64.b64encode(m.value).decode()}
    if m.kind == "vector":
        return {"data": [float(v) for v in m.value]}
    return {"data": m.value}


def write_json(
    path: Path,
    messages: Sequence[Msg],
    *,
    message_encoding: str = "json",
    indexed: bool = True,
    chunk_size: int = 1024 * 1024,
    schema_names: dict[str, str] | None = None,
) -> Path:
    """Write with mcap's Writer, JSON messages with jsonschema schemas.

    ``indexed=False`` writes no chunks and no index (a reader must scan it in
    file order); a small ``chunk_size`` gives several chunks; ``schema_names``:
    topic -> schema name (default: the message kind).
    """
    from mcap.writer import IndexType, Writer

    with path.open("wb") as f:
        writer = (
            Writer(f, chunk_size=chunk_size)
            if indexed
            else Writer(f, use_chunking=False, index_types=IndexType.NONE)
        )
        writer.start()
        channels: dict[str, int] = {}
        for m in messages:
            if m.topic not in channels:
                kind = "foxglove.CompressedVideo" if m.kind in VIDEO_KINDS else m.kind
                sid = writer.register_schema(
                    name=(schema_names or {}).get(m.topic, kind),
                    encoding="jsonschema",
                    data=json.dumps({"type": "object"}).encode(),
                )
                channels[m.topic] = writer.register_channel(
                    topic=m.topic, message_encoding=message_encoding, schema_id=sid
                )
            writer.add_message(
                channel_id=channels[m.topic],
                log_time=m.log_time,
                data=json.dumps(_json_payload(m)).encode(),
                publish_time=m.log_time,
            )
        writer.finish()
    return path


#: The CDR header PlotJuggler's test generator writes: representation id 0x0000 (CDR_BE).
BIG_ENDIAN_HEADER = bytes(4)


def write_float64(
    path: Path,
    series: dict[str, Sequence[float]],
    *,
    header: bytes = BIG_ENDIAN_HEADER,
    period_ns: int = 100 * MS,
) -> Path:
    """An MCAP of ``std_msgs/Float64`` topics (one message per value, every ``period_ns``)
    whose messages are ``header`` then the value little-endian: by default the
    big-endian header over a little-endian payload of PlotJuggler's test files."""
    import struct

    from mcap.writer import Writer

    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        sid = w.register_schema("std_msgs/msg/Float64", "ros2msg", b"float64 data\n")
        ids = {topic: w.register_channel(topic, "cdr", sid) for topic in series}
        for k in range(max(len(v) for v in series.values())):
            for topic, values in series.items():
                if k < len(values):
                    t = T0 + k * period_ns
                    data = header + struct.pack("<d", values[k])
                    w.add_message(ids[topic], log_time=t, data=data, publish_time=t)
        w.finish()
    return path


WRITERS = {"ros2": write_ros2, "protobuf": write_protobuf, "json": write_json}


#: Topic maps for the three writers (same scenario, same topics).
def topic_map_toml(
    flavor: str = "ros2",
    *,
    camera: bool = True,
    clock: str = 'topic = "/teleop/action"',
    extra: str = "",
    state_max_age: float = 0.5,
    success: bool = True,
    cameras: dict[str, float] | None = None,
) -> str:
    """The TOML topic map of a ``docking_messages`` recording in ``flavor``.

    ``cameras``: further ``[cameras.<name>]`` tables (name -> max_age in s) on
    the topics of :class:`Camera`.
    """
    fields = '["x", "y", "z"]' if flavor == "protobuf" else '["d", "phi", "alpha"]'
    action_field = "value" if flavor == "protobuf" else "data"
    flag_field = action_field
    text = f"""
fps = 10
task = "dock forward"
robot_type = "nao"
[clock]
{clock}
[state]
topic = "/perception/state"
fields = {fields}
max_age = {state_max_age}
[action]
topic = "/teleop/action"
field = "{action_field}"
names = ["F", "B", "L", "R", "TL", "TR"]
"""
    if camera:
        text += '[cameras.head]\ntopic = "/camera/head/image_raw"\nmax_age = 0.2\n'
    for name, max_age in (cameras or {}).items():
        text += f'[cameras.{name}]\ntopic = "/camera/{name}/image_raw"\nmax_age = {max_age}\n'
    if success:
        text += f'[success]\ntopic = "/docked"\nfield = "{flag_field}"\n'
    return text + extra

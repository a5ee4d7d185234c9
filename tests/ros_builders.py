"""Build small ROS 1 bags and rosbag2 bags for tests (rosbags' writers).

The turtlesim-style recording: ``/turtle1/pose`` (``turtlesim/msg/Pose``, a
custom type carried by the bag itself) at 50 Hz and ``/turtle1/cmd_vel``
(``geometry_msgs/msg/Twist``) at 5 Hz, as ``turtle_teleop_key`` logs them.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

T0 = 1_700_000_000_000_000_000
POSE, CMD = "/turtle1/pose", "/turtle1/cmd_vel"
POSE_TYPE, TWIST_TYPE = "turtlesim/msg/Pose", "geometry_msgs/msg/Twist"
POSE_DEF = (
    "float32 x\nfloat32 y\nfloat32 theta\nfloat32 linear_velocity\nfloat32 angular_velocity\n"
)


@dataclass(frozen=True)
class RosMsg:
    topic: str
    log_time: int
    msgtype: str
    values: dict[str, Any]


def turtle_messages(seconds: float = 2.0, *, t0: int = T0) -> list[RosMsg]:
    """Poses every 20 ms, a command every 200 ms (between poses), in time order."""
    out: list[RosMsg] = []
    for k in range(round(seconds * 50)):
        t = t0 + k * 20_000_000
        out.append(RosMsg(POSE, t, POSE_TYPE, {"x": 1.0 + 0.01 * k, "y": 2.0, "theta": 0.1 * k}))
        if k % 10 == 5:
            lin, ang = 2.0 if (k // 10) % 2 else 0.0, 0.5 * ((k // 10) % 3 - 1)
            out.append(RosMsg(CMD, t + 1_000_000, TWIST_TYPE, {"linear.x": lin, "angular.z": ang}))
    return out


def _typestore(kind: str) -> Any:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
    store.register(get_types_from_msg(POSE_DEF, POSE_TYPE))
    return store


def _message(store: Any, m: RosMsg) -> Any:
    if m.msgtype == POSE_TYPE:
        cls = store.types[POSE_TYPE]
        v = m.values
        return cls(x=v["x"], y=v["y"], theta=v["theta"], linear_velocity=0.0, angular_velocity=0.0)
    if m.msgtype == TWIST_TYPE:
        vec = store.types["geometry_msgs/msg/Vector3"]
        v = m.values
        return store.types[TWIST_TYPE](
            linear=vec(x=v.get("linear.x", 0.0), y=0.0, z=0.0),
            angular=vec(x=0.0, y=0.0, z=v.get("angular.z", 0.0)),
        )
    if m.msgtype == "sensor_msgs/msg/JointState":
        hdr = store.types["std_msgs/msg/Header"]
        stamp = store.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0)
        names = list(m.values)
        return store.types[m.msgtype](
            header=hdr(stamp=stamp, frame_id=""),
            name=names,
            position=np.array([m.values[n] for n in names], dtype=np.float64),
            velocity=np.zeros(0),
            effort=np.zeros(0),
        )
    raise ValueError(m.msgtype)


def write_ros1(
    path: Path,
    messages: Sequence[RosMsg],
    *,
    compression: str | None = None,
    chunk_threshold: int | None = None,
) -> Path:
    """A ROS 1 bag of ``messages`` in the given order (compression: None | bz2 | lz4)."""
    from rosbags.rosbag1 import Writer

    store = _typestore("ros1")
    writer = Writer(path)
    if compression is not None:
        writer.set_compression(Writer.CompressionFormat[compression.upper()])
    if chunk_threshold is not None:
        writer.chunk_threshold = chunk_threshold
    conns: dict[str, Any] = {}
    with writer:
        for m in messages:
            if m.topic not in conns:
                conns[m.topic] = writer.add_connection(m.topic, m.msgtype, typestore=store)
            data = store.serialize_ros1(_message(store, m), m.msgtype)
            writer.write(conns[m.topic], m.log_time, data)
    return path


def write_rosbag2(
    path: Path,
    messages: Sequence[RosMsg],
    *,
    storage: str = "sqlite3",
    definitions: bool = True,
    compression: str | None = None,
) -> Path:
    """A rosbag2 bag directory; ``definitions=False`` drops the message definitions
    (as bags before Iron had none); ``compression``: ``"message"`` or ``"file"`` (zstd,
    by rosbags' own writer)."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    store = _typestore("ros2")
    plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
    conns: dict[str, Any] = {}
    bag = Writer(path, version=8, storage_plugin=plugin)
    if compression is not None:
        bag.set_compression(CompressionMode[compression.upper()], CompressionFormat.ZSTD)
    with bag as writer:
        for m in messages:
            if m.topic not in conns:
                conns[m.topic] = writer.add_connection(m.topic, m.msgtype, typestore=store)
            data = store.serialize_cdr(_message(store, m), m.msgtype)
            writer.write(conns[m.topic], m.log_time, data)
    if not definitions:
        db = next(path.glob("*.db3"))
        with sqlite3.connect(db) as conn:
            conn.execute("DELETE FROM message_definitions")
        conn.close()
    return path


def _set_compression(meta: Path, mode: str, rename: dict[str, str]) -> None:
    from ruamel.yaml import YAML

    yaml = YAML(typ="safe", pure=True)
    data = yaml.load(meta.read_text())
    info = data["rosbag2_bagfile_information"]
    info["compression_mode"], info["compression_format"] = mode, "zstd"
    info["relative_file_paths"] = [rename.get(f, f) for f in info["relative_file_paths"]]
    for entry in info.get("files") or []:
        entry["path"] = rename.get(entry["path"], entry["path"])
    with meta.open("w") as fh:
        yaml.dump(data, fh)


def compress_bag_files(bag: Path) -> Path:
    """rosbag2's file mode done by hand, in place (on a copy): every storage file becomes
    one zstd stream ``NAME.zstd`` and ``metadata.yaml`` says ``FILE`` / ``zstd`` and lists
    the new names (what ``rosbag2_compression``'s SequentialCompressionWriter leaves)."""
    import zstandard

    rename: dict[str, str] = {}
    for f in sorted(bag.iterdir()):
        if f.name == "metadata.yaml" or f.suffix == ".zstd":
            continue
        with f.open("rb") as src, (f.parent / f"{f.name}.zstd").open("wb") as dst:
            zstandard.ZstdCompressor().copy_stream(src, dst, size=f.stat().st_size)
        f.unlink()
        rename[f.name] = f"{f.name}.zstd"
    _set_compression(bag / "metadata.yaml", "FILE", rename)
    return bag


def compress_db3_messages(bag: Path) -> Path:
    """rosbag2's message mode done by hand, in place (on a copy): every payload of the
    bag's ``.db3`` files becomes one zstd frame (with its content size, as
    ``ZSTD_compress`` writes), and ``metadata.yaml`` says ``MESSAGE`` / ``zstd``."""
    import zstandard

    comp = zstandard.ZstdCompressor()
    for db3 in sorted(bag.glob("*.db3")):
        with sqlite3.connect(db3) as conn:
            rows = conn.execute("SELECT id, data FROM messages").fetchall()
            for mid, data in rows:
                packed = comp.compress(data)
                conn.execute("UPDATE messages SET data = ? WHERE id = ?", (packed, mid))
        conn.close()
    _set_compression(bag / "metadata.yaml", "MESSAGE", {})
    return bag


def set_cdr_header(db3: Path, topic: str, header: bytes) -> None:
    """Overwrite the 4-byte CDR header of every ``topic`` message of a rosbag2 ``.db3``
    (``bytes(4)``: big-endian over the little-endian payload, as some writers do)."""
    with sqlite3.connect(db3) as conn:
        (tid,) = conn.execute("SELECT id FROM topics WHERE name = ?", (topic,)).fetchone()
        rows = conn.execute("SELECT id, data FROM messages WHERE topic_id = ?", (tid,)).fetchall()
        for mid, data in rows:
            conn.execute("UPDATE messages SET data = ? WHERE id = ?", (header + data[4:], mid))
    conn.close()


def set_wal(db3: Path) -> None:
    """Switch a .db3 to WAL journal mode (a reader then writes -wal/-shm beside it)."""
    conn = sqlite3.connect(db3)
    assert conn.execute("PRAGMA journal_mode=WAL").fetchone()[0] == "wal"
    conn.close()


TURTLE_MAP = f"""
fps = 5
task = "drive the turtle"
[clock]
topic = "{CMD}"
[state]
topic = "{POSE}"
fields = ["x", "y", "theta"]
max_age = 0.1
[action]
topic = "{CMD}"
fields = ["linear.x", "angular.z"]
"""

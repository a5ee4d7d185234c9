"""Open any recording: the reader is picked from the content, through one table.

:func:`open_recording` picks the reader from the file's content (magic
bytes, then the suffix; a bag directory by its ``metadata.yaml``; a zstd stream is a
file-compressed rosbag2 storage file), never from
the name alone (a bag directory may be called ``x.mcap``), through the
:data:`OPENERS` table.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

from dockrl.datasets.recordings.compression import ZSTD_MAGIC
from dockrl.datasets.recordings.limits import Limits
from dockrl.datasets.recordings.mcap import McapSource
from dockrl.datasets.recordings.model import BAG_METADATA, DEFAULT_ROS_DISTRO, Recording
from dockrl.datasets.recordings.ros2_schemas import Ros2Definitions
from dockrl.datasets.recordings.rosbag import Ros1Bag, Rosbag2
from dockrl.errors import SourceError


def _open_mcap(
    path: Path, ros2: Ros2Definitions, scratch: Path | None, limits: Limits
) -> Recording:
    return McapSource(path, ros2=ros2, limits=limits)


def _open_ros1(
    path: Path, ros2: Ros2Definitions, scratch: Path | None, limits: Limits
) -> Recording:
    return Ros1Bag(path, limits)


def _open_rosbag2(
    path: Path, ros2: Ros2Definitions, scratch: Path | None, limits: Limits
) -> Recording:
    return Rosbag2(
        path,
        ros_distro=ros2.distro,
        typestore_types=ros2.typestore_types,
        cdr_little_endian=ros2.cdr_little_endian,
        scratch=scratch,
        limits=limits,
    )


#: kind -> opener(path, ROS 2 definitions, scratch directory, size caps). ``rosbag2``
#: covers bag directories and lone storage files (``.db3``, and zstd-compressed
#: ``.db3.zstd`` / ``.mcap.zstd``).
OPENERS: dict[str, Callable[[Path, Ros2Definitions, Path | None, Limits], Recording]] = {
    "mcap": _open_mcap,
    "ros1": _open_ros1,
    "rosbag2": _open_rosbag2,
}
#: Leading bytes -> kind (the content decides, not the name).
MAGICS: tuple[tuple[bytes, str], ...] = (
    (b"\x89MCAP", "mcap"),
    (b"#ROSBAG V", "ros1"),  # 2.0 is read; another version is a one-line error
    (b"SQLite format 3\x00", "rosbag2"),
    (ZSTD_MAGIC, "rosbag2"),  # a file-compressed rosbag2 storage file
)
#: Suffix -> kind, when the content says nothing (the reader then names the problem).
SUFFIXES: dict[str, str] = {
    ".mcap": "mcap",
    ".bag": "ros1",
    ".db3": "rosbag2",
    ".zstd": "rosbag2",
}


def recording_kind(path: Path) -> str:
    """The :data:`OPENERS` key for ``path``; SourceError when it is no recording."""
    if path.is_dir():
        if (path / BAG_METADATA).is_file():
            return "rosbag2"
        msg = f"{path}: a directory without {BAG_METADATA} is not a bag (give its files)"
        raise SourceError(msg)
    try:
        with path.open("rb") as fh:
            head = fh.read(16)
    except OSError as err:
        msg = f"{path}: cannot open: {err.strerror or err}"
        raise SourceError(msg) from err
    for magic, kind in MAGICS:
        if head.startswith(magic):
            return kind
    kind_opt = SUFFIXES.get(path.suffix.lower())
    if kind_opt is None:
        msg = (
            f"{path}: not a recording (expected an MCAP file, a ROS 1 .bag, a rosbag2 .db3 "
            f"or a bag directory with {BAG_METADATA})"
        )
        raise SourceError(msg)
    return kind_opt


def open_recording(
    path: str | Path,
    *,
    ros_distro: str | None = None,
    typestore_types: Iterable[str] = (),
    cdr_little_endian: Iterable[str] = (),
    scratch: str | Path | None = None,
    limits: Limits | None = None,
) -> Recording:
    """Open any supported recording (a context manager).

    ``ros_distro``: the ROS 2 typestore for topics the recording does not
    define (rosbag2 bags without definitions whose metadata names no
    distribution, MCAP schemas with empty text; default
    :data:`DEFAULT_ROS_DISTRO`); ``typestore_types``: ROS 2 types always
    decoded from that typestore; ``cdr_little_endian``: ROS 2 topics decoded
    little-endian whatever their CDR header says
    (:mod:`~dockrl.datasets.recordings.ros2_schemas`; a ROS 1 bag has no CDR header, so
    the caller rejects the key for it: :func:`~dockrl.datasets.recordings.model.require_cdr`);
    ``scratch``: the directory a file-compressed rosbag2 storage file is decompressed
    into (a private temporary inside it, removed on close; default: the system's).
    ``limits``: the caps on declared chunk sizes (:mod:`~dockrl.datasets.recordings.limits`).
    """
    path = Path(path)
    ros2 = Ros2Definitions(ros_distro or DEFAULT_ROS_DISTRO, typestore_types, cdr_little_endian)
    return OPENERS[recording_kind(path)](
        path, ros2, None if scratch is None else Path(scratch), limits or Limits()
    )

"""What every recording reader shares: messages, channels, the reader protocol.

A *recording* is one input of ingest: an MCAP file, a ROS 1 ``.bag``, a
rosbag2 ``.db3`` file alone, or a rosbag2 bag directory (``metadata.yaml``
plus its ``.db3`` / ``.mcap`` storage files — a split bag is one recording).
The readers (``mcap_source``, ``rosbag_source``) implement :class:`Recording`
and yield :class:`SourceMessage` objects that decode lazily, so a topic the
topic map does not use is never decoded; ``sources.open_recording`` picks
the reader.

:func:`find_recordings` expands the inputs of ``dockrl ingest``: files as
given, directories searched recursively, a bag directory counting as one
input (not as its files).
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from dockrl.errors import McapFormatError, SourceError, TopicMapError
from dockrl.io.oserrors import what_it_is

_MISSING = object()
#: Reading orders: ``log_time`` (default; the readers sort) or ``file`` (as stored).
ORDERS = ("log_time", "file")
#: The ROS 2 typestore used when a recording carries no message definitions.
DEFAULT_ROS_DISTRO = "humble"
#: Suffixes searched in directories (a bag directory is found by its metadata.yaml).
RECORDING_SUFFIXES = (".mcap", ".bag", ".db3", ".zstd")
BAG_METADATA = "metadata.yaml"


@dataclass(frozen=True)
class ChannelInfo:
    """What a recording says about one topic (``message_count`` None when unknown)."""

    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    message_count: int | None


class SourceMessage:
    """One message: ``topic``, ``log_time`` (ns) and a lazily decoded payload."""

    __slots__ = ("_decoded", "_decoder", "_error", "data", "log_time", "path", "topic")

    def __init__(
        self,
        path: str,
        topic: str,
        log_time: int,
        data: bytes,
        decoder: Callable[[bytes], Any],
        error: type[SourceError] = McapFormatError,
    ) -> None:
        self.path = path
        self.topic = topic
        self.log_time = log_time
        self.data = data
        self._decoder = decoder
        self._error = error
        self._decoded: Any = _MISSING

    def decode(self) -> Any:
        """The decoded message (cached); a corrupt payload raises a one-line SourceError."""
        if self._decoded is _MISSING:
            try:
                self._decoded = self._decoder(self.data)
            except SourceError:
                raise
            except Exception as err:  # any decoder failure is corrupt input
                msg = (
                    f"{self.path}: topic {self.topic}: cannot decode the message at "
                    f"log_time {self.log_time}: {describe(err)}"
                )
                raise self._error(msg) from err
        return self._decoded


def describe(err: BaseException, limit: int = 240) -> str:
    """``Type: message`` of a library's exception on one line (whitespace folded, cut)."""
    text = " ".join(str(err).split())
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


class Recording(Protocol):
    """What ingest and inspect need of an open recording."""

    path: Path
    #: ``mcap`` | ``ros1`` | ``rosbag2-sqlite`` | ``rosbag2-mcap``
    format: str
    channels: dict[str, ChannelInfo]

    @property
    def decoded_with(self) -> dict[str, str]:
        """Topic -> where its definition came from, for the decoded topics whose
        definition is not the recording's own (e.g. a ROS 2 typestore's)."""
        ...

    @property
    def cdr_big_endian(self) -> dict[str, str]:
        """Topic -> how it was decoded, for the decoded ROS 2 topics whose first message's
        CDR header says big-endian (``ros2_schemas.Ros2Definitions.byte_order``)."""
        ...

    def iter_messages(
        self, topics: Iterable[str], *, order: str = "log_time"
    ) -> Iterator[SourceMessage]:
        """Messages of ``topics`` in ``order`` (decoded only on ``.decode()``)."""
        ...

    def close(self) -> None:
        """Release the files."""
        ...

    def __enter__(self) -> Recording: ...

    def __exit__(self, *exc: object) -> None: ...


def require_topics(
    rec: Recording, topics: Iterable[str], *, nonempty: Iterable[str] | None = None
) -> None:
    """Raise TopicMapError naming the first mapped topic the recording lacks, or that has
    no messages among ``nonempty`` (default: all ``topics``)."""
    topics = set(topics)
    must_have = topics if nonempty is None else set(nonempty)
    for topic in sorted(topics | must_have):
        info = rec.channels.get(topic)
        if info is None:
            msg = (
                f"{rec.path}: topic {topic}: mapped in the topic map but not in the "
                f"recording (topics: {sorted(rec.channels)})"
            )
            raise TopicMapError(msg)
        if info.message_count == 0 and topic in must_have:
            msg = f"{rec.path}: topic {topic}: mapped in the topic map but has no messages"
            raise TopicMapError(msg)


def require_cdr(rec: Recording, topics: Iterable[str], source: str, key: str) -> None:
    """Raise TopicMapError (naming the map ``source`` and ``key``) for the first of
    ``topics`` that is not a ROS 2 ``cdr`` topic of the recording (a ROS 1 bag's
    messages and protobuf / JSON ones have no CDR header to override)."""
    for topic in sorted(topics):
        info = rec.channels.get(topic)
        if info is None or info.message_encoding == "cdr":
            continue  # a missing topic is require_topics' error
        what = (
            "a ROS 1 bag has no CDR header (its messages are always little-endian)"
            if rec.format == "ros1"
            else f"its encoding is {info.message_encoding!r}, which has no CDR header"
        )
        msg = f"{source}: {key}: topic {topic} of {rec.path}: {what}; list only ROS 2 cdr topics"
        raise TopicMapError(msg)


def check_order(path: Path, order: str) -> None:
    """Raise SourceError unless ``order`` is one of :data:`ORDERS`."""
    if order not in ORDERS:
        msg = f"{path}: order: expected one of {list(ORDERS)}, got {order!r}"
        raise SourceError(msg)


def find_recordings(inputs: Sequence[str | Path]) -> list[Path]:
    """Files as given; directories as their recordings (sorted, recursive; a bag dir is one)."""
    out: list[Path] = []
    for item in inputs:
        path = Path(item)
        if path.is_dir():
            found = _search(path)
            if not found:
                msg = (
                    f"{path}: directory holds no recording (.mcap, .bag, .db3 or a bag "
                    f"directory with {BAG_METADATA})"
                )
                raise SourceError(msg)
            out.extend(found)
        elif path.is_file():
            out.append(path)
        else:
            kind = what_it_is(path)  # a fifo or a device is not "missing"
            msg = (
                f"{path}: {kind}, not a recording file"
                if kind
                else f"{path}: no such file or directory"
            )
            raise SourceError(msg)
    if not out:
        msg = "inputs: no recording given"
        raise SourceError(msg)
    dupes = [p for p, n in Counter(p.resolve() for p in out).items() if n > 1]
    if dupes:
        msg = f"{dupes[0]}: given more than once"
        raise SourceError(msg)
    return out


def _search(root: Path) -> list[Path]:
    """The recordings under ``root``; symlinked directories are followed, each real
    directory searched once (a link back up the tree is a loop, not searched again)."""
    if (root / BAG_METADATA).is_file():
        return [root]
    found: list[Path] = []
    seen: set[str] = set()
    for dirpath, dirnames, filenames in os.walk(root, followlinks=True):
        here = Path(dirpath)
        real = os.path.realpath(here)
        if real in seen:
            dirnames[:] = []  # a symlink loop, or a second link to a searched directory
            continue
        seen.add(real)
        if here != root and BAG_METADATA in filenames:
            found.append(here)
            dirnames[:] = []
            continue
        dirnames.sort()
        found.extend(
            here / f
            for f in filenames
            if Path(f).suffix.lower() in RECORDING_SUFFIXES and (here / f).is_file()
        )
    return sorted(found)

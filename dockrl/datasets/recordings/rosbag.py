"""ROS bags: ROS 1 ``.bag`` files and rosbag2 bags (directories or a ``.db3`` alone).

Read through ``rosbags`` (the ROS 1 reader; the typestores and CDR / ROS 1
deserializers) and, for rosbag2 sqlite storage, the standard library's
``sqlite3`` opened read-only and ``immutable`` (so a WAL-mode ``.db3`` never
gets ``-wal`` / ``-shm`` files beside it, and nothing is written anywhere
near the input). rosbag2 MCAP storage files go through
:class:`~dockrl.datasets.recordings.mcap.McapSource`.

A bag directory's ``metadata.yaml`` is used only for the storage files (read
in order; a split bag is one recording), their format and the ROS
distribution — never to select connections (its QoS may differ from the
storage's, which makes a reader that matches on it return no message).

Message definitions come from the recording where it carries them (ROS 1
connection headers, the rosbag2 ``message_definitions`` table, MCAP
schemas); otherwise from the ROS 2 typestore of the distribution the bag's
metadata names, else ``ros_distro`` (``--ros-distro``) — the choices of
:class:`~dockrl.datasets.recordings.ros2_schemas.Ros2Definitions`, one per bag, shared
by its storage files. Decoders are built on a topic's first decoded message,
so unmapped topics are never decoded.
"""

from __future__ import annotations

import heapq
import sqlite3
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path, PurePath
from typing import Any

from dockrl.datasets.recordings.compression import (
    Decompressed,
    check_compression,
    decompress_message,
    inner_head,
    is_zstd,
)
from dockrl.datasets.recordings.limits import Limits, check_chunk_size, inflate
from dockrl.datasets.recordings.model import (
    BAG_METADATA,
    ChannelInfo,
    SourceMessage,
    check_order,
    describe,
    require_topics,
)
from dockrl.datasets.recordings.ros1_scan import ScannedBag, check_version
from dockrl.datasets.recordings.ros2_schemas import (
    ROS2_DISTROS,
    Decoder,
    Ros2Definitions,
    Ros2Reports,
    check_distro,
    store_from_definition,
)
from dockrl.errors import BagFormatError, SourceError


class _Lazy:
    """A decoder built on first use (and cached), so unused topics are never parsed;
    ``build`` gets the first message (its CDR header sets the byte order)."""

    __slots__ = ("_build", "_real")

    def __init__(self, build: Callable[[bytes], Decoder]) -> None:
        self._build = build
        self._real: Decoder | None = None

    def __call__(self, data: bytes) -> Any:
        if self._real is None:
            self._real = self._build(data)
        return self._real(data)


class _Closing:
    """Context-manager plumbing shared by the bag readers."""

    def close(self) -> None:
        """Release the files."""

    def __enter__(self) -> Any:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def require_topics(self, topics: Iterable[str], *, nonempty: Iterable[str] = ()) -> None:
        """Raise TopicMapError naming the first mapped topic that is missing (or empty,
        among ``nonempty``)."""
        require_topics(self, topics, nonempty=nonempty)  # type: ignore[arg-type]


# --- rosbag2 sqlite3 storage --------------------------------------------------
class SqliteStorage(Ros2Reports, _Closing):
    """One rosbag2 ``.db3`` storage file, opened read-only and immutable."""

    format = "rosbag2-sqlite"

    def __init__(self, path: Path, *, ros2: Ros2Definitions) -> None:
        self.path = path
        self.ros2 = ros2
        uri = f"{path.resolve().as_uri()}?mode=ro&immutable=1"
        try:
            self._db = sqlite3.connect(uri, uri=True, check_same_thread=False)
        except sqlite3.Error as err:
            msg = f"{path}: cannot open the sqlite3 file: {describe(err)}"
            raise BagFormatError(msg) from err
        try:
            self._load()
        except BagFormatError:
            self._db.close()
            raise
        except Exception as err:  # a corrupt file can break any step of the schema reading
            self._db.close()
            msg = f"{path}: not a readable rosbag2 sqlite3 file: {describe(err)}"
            raise BagFormatError(msg) from err

    def _query(self, sql: str, args: tuple[Any, ...] = ()) -> list[Any]:
        try:
            return self._db.execute(sql, args).fetchall()
        except (sqlite3.Error, UnicodeDecodeError, ValueError, OverflowError) as err:
            msg = f"{self.path}: not a readable rosbag2 sqlite3 file: {describe(err)}"
            raise BagFormatError(msg) from err

    def _columns(self, table: str) -> set[str]:
        return {row[1] for row in self._query(f"PRAGMA table_info({table})")}

    def _load(self) -> None:
        tables = {r[0] for r in self._query("SELECT name FROM sqlite_master WHERE type='table'")}
        if not {"messages", "topics"} <= tables:
            msg = f"{self.path}: not a rosbag2 sqlite3 file (no messages/topics tables)"
            raise BagFormatError(msg)
        if "schema" in tables and "ros_distro" in self._columns("schema"):
            rows = self._query("SELECT ros_distro FROM schema")
            self.file_distro = str(rows[0][0]) if rows and rows[0][0] else None
        else:
            self.file_distro = None
        defs: dict[str, tuple[str, str]] = {}
        if "message_definitions" in tables:
            for name, enc, text in self._query(
                "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions"
            ):
                defs[str(name)] = (str(enc), str(text or ""))
        counts = dict(self._query("SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id"))
        self._topics: dict[int, tuple[str, str, str]] = {}
        channels: dict[str, ChannelInfo] = {}
        for tid, name, msgtype, fmt in self._query(
            "SELECT id, name, type, serialization_format FROM topics ORDER BY id"
        ):
            topic, msgtype = str(name), str(msgtype)
            self._topics[int(tid)] = (topic, msgtype, str(fmt))
            enc = defs.get(msgtype, ("", ""))[0]
            count = int(counts.get(tid, 0))
            prev = channels.get(topic)
            if prev is not None:
                count += prev.message_count or 0
            channels[topic] = ChannelInfo(topic, str(fmt), msgtype, enc, count)
        self.channels = channels
        self._defs = defs
        self._decoders: dict[int, Decoder] = {}

    def _decoder(self, tid: int) -> Decoder:
        dec = self._decoders.get(tid)
        if dec is None:
            topic, msgtype, fmt = self._topics[tid]
            enc, text = self._defs.get(msgtype, ("", ""))
            kind = enc.removeprefix("ros2")

            def build(first: bytes) -> Decoder:
                where = f"{self.path}: topic {topic}"
                decoder = self.ros2.decoder(where, topic, msgtype, fmt, kind, text)
                return self.ros2.byte_order(topic, first, decoder)

            dec = self._decoders[tid] = _Lazy(build)
        return dec

    def first_payload(self) -> bytes:
        """The first stored message's bytes (b"" without messages)."""
        rows = self._query("SELECT data FROM messages ORDER BY id LIMIT 1")
        return bytes(rows[0][0]) if rows and rows[0][0] is not None else b""

    def iter_messages(
        self, topics: Iterable[str], *, order: str = "log_time"
    ) -> Iterator[SourceMessage]:
        """Messages of ``topics`` by timestamp (``log_time``) or as stored (``file``)."""
        check_order(self.path, order)
        wanted = set(topics)
        ids = [tid for tid, (topic, _, _) in self._topics.items() if topic in wanted]
        if not ids:
            return
        sort = "timestamp, id" if order == "log_time" else "id"
        marks = ",".join("?" * len(ids))
        sql = f"SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN ({marks}) "
        path = str(self.path)
        try:
            cursor = self._db.execute(sql + f"ORDER BY {sort}", tuple(ids))
            for tid, stamp, data in cursor:
                yield SourceMessage(
                    path,
                    self._topics[tid][0],
                    int(stamp),
                    bytes(data),
                    self._decoder(tid),
                    BagFormatError,
                )
        except (sqlite3.Error, UnicodeDecodeError, ValueError, OverflowError) as err:
            msg = f"{self.path}: corrupt rosbag2 sqlite3 file: {describe(err)}"
            raise BagFormatError(msg) from err

    def close(self) -> None:
        self._db.close()


# --- rosbag2 (a bag directory or a lone .db3) ----------------------------------
def _yaml_error(path: Path, key: str, text: str) -> BagFormatError:
    return BagFormatError(f"{path}: {key}: {text}")


def read_bag_metadata(path: Path) -> dict[str, Any]:
    """``rosbag2_bagfile_information`` of a ``metadata.yaml`` (checked keys only)."""
    from ruamel.yaml import YAML

    try:
        data = YAML(typ="safe", pure=True).load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as err:
        msg = f"{path}: cannot read: {describe(err)}"
        raise BagFormatError(msg) from err
    except Exception as err:  # ruamel raises many YAMLError subclasses and others
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        msg = f"{path}: not valid YAML: {first}"
        raise BagFormatError(msg) from err
    info = data.get("rosbag2_bagfile_information") if isinstance(data, dict) else None
    if not isinstance(info, dict):
        raise _yaml_error(path, "rosbag2_bagfile_information", "missing (not a rosbag2 bag)")
    storage = info.get("storage_identifier")
    if not isinstance(storage, str):
        raise _yaml_error(path, "storage_identifier", f"expected a string, got {storage!r}")
    files = info.get("relative_file_paths")
    if not isinstance(files, list) or not files or not all(isinstance(f, str) for f in files):
        raise _yaml_error(path, "relative_file_paths", f"expected a list of files, got {files!r}")
    compression = check_compression(
        path, info.get("compression_mode"), info.get("compression_format")
    )
    distro = info.get("ros_distro")
    return {
        "storage": storage,
        "files": files,
        "ros_distro": distro if isinstance(distro, str) else None,
        "compression": compression,
    }


#: storage_identifier -> (format, opener of one storage file).
STORAGES: dict[str, tuple[str, Callable[[Path, Ros2Definitions], Any]]] = {
    "sqlite3": ("rosbag2-sqlite", lambda p, d: SqliteStorage(p, ros2=d)),
    "mcap": ("rosbag2-mcap", lambda p, d: _mcap_storage(p, d)),
}


def _mcap_storage(path: Path, ros2: Ros2Definitions) -> Any:
    from dockrl.datasets.recordings.mcap import McapSource

    return McapSource(path, ros2=ros2)


class Rosbag2(Ros2Reports, _Closing):
    """A rosbag2 bag: a directory with ``metadata.yaml``, or one storage file alone.

    ``ros_distro``: the typestore when the bag names no distribution;
    ``typestore_types``: types decoded from the typestore, never from the
    bag's definitions; ``cdr_little_endian``: topics decoded little-endian
    whatever their CDR header says (see :mod:`~dockrl.datasets.recordings.ros2_schemas`);
    ``scratch``: where file-mode compressed storage files are decompressed
    (:mod:`~dockrl.datasets.recordings.compression`; default: the system's
    temporary directory); ``limits``: the size cap of a message-mode payload.
    ``compression`` is ``None``, ``"zstd (message)"`` or ``"zstd (file)"``.
    """

    def __init__(
        self,
        path: Path,
        *,
        ros_distro: str,
        typestore_types: Iterable[str] = (),
        cdr_little_endian: Iterable[str] = (),
        scratch: Path | None = None,
        limits: Limits | None = None,
    ) -> None:
        self.path = path
        self.limits = limits or Limits()
        check_distro(ros_distro)  # an unknown distribution fails before any reading
        self.ros2 = Ros2Definitions(ros_distro, typestore_types, cdr_little_endian)
        meta_distro: str | None = None
        mode: str | None = None
        if path.is_dir():
            files, storage, meta_distro, mode = _bag_files(path)
        else:
            files, storage = [path], None
        self._parts: list[Any] = []
        self._temps: list[Decompressed] = []
        try:
            for f in files:
                storage, file_mode = self._open_part(f, storage, scratch)
                mode = mode or file_mode
            if mode is None and not path.is_dir():
                mode = _lone_db3_mode(self._parts[0])
        except BaseException:
            self.close()
            raise
        self.format = STORAGES[storage or "sqlite3"][0]
        self._message_mode = mode == "message"
        self.compression = f"zstd ({mode})" if mode else None
        candidates = [meta_distro, *(getattr(p, "file_distro", None) for p in self._parts)]
        self.distro = self.ros2.distro = next(
            (d for d in candidates if d in ROS2_DISTROS), ros_distro
        )
        self.channels = _merge_channels(self._parts)

    def _open_part(
        self, f: Path, storage: str | None, scratch: Path | None
    ) -> tuple[str, str | None]:
        """Open storage file ``f`` (decompressed first when its content is zstd): its
        storage identifier and ``"file"`` when it was file-compressed."""
        with f.open("rb") as fh:
            head = fh.read(16)
        if not is_zstd(head):
            kind = storage or ("mcap" if head.startswith(b"\x89MCAP") else "sqlite3")
            self._parts.append(STORAGES[kind][1](f, self.ros2))
            return kind, None
        inner = inner_head(f)
        kind = storage or ("mcap" if inner.startswith(b"\x89MCAP") else "sqlite3")
        temp = Decompressed(f, scratch)
        self._temps.append(temp)
        try:
            part = STORAGES[kind][1](temp.path, self.ros2)
        except SourceError as err:  # name the input, not the temporary copy
            raise type(err)(str(err).replace(str(temp.path), str(f))) from err
        part.path = f
        self._parts.append(part)
        return kind, "file"

    def iter_messages(
        self, topics: Iterable[str], *, order: str = "log_time"
    ) -> Iterator[SourceMessage]:
        """Messages of every storage file, merged by log time (or file after file)."""
        check_order(self.path, order)
        wanted = sorted(set(topics))
        streams = [p.iter_messages(wanted, order=order) for p in self._parts]
        if order == "file" or len(streams) == 1:
            merged: Iterator[SourceMessage] = (m for stream in streams for m in stream)
        else:
            merged = heapq.merge(*streams, key=lambda m: m.log_time)
        if not self._message_mode:
            yield from merged
            return
        for m in merged:
            m.data = decompress_message(m.path, m.topic, m.data, self.limits)
            yield m

    def close(self) -> None:
        for part in self._parts:
            part.close()
        self._parts = []
        for temp in getattr(self, "_temps", []):
            temp.close()
        self._temps = []


def _bag_files(path: Path) -> tuple[list[Path], str, str | None, str | None]:
    """A bag directory's storage files, storage, ROS distribution and compression mode."""
    meta = read_bag_metadata(path / BAG_METADATA)
    if meta["storage"] not in STORAGES:
        raise _yaml_error(
            path / BAG_METADATA,
            "storage_identifier",
            f"unsupported storage {meta['storage']!r} (supported: {sorted(STORAGES)})",
        )
    files = [path / PurePath(f).name for f in meta["files"]]
    for i, f in enumerate(files):
        if not f.is_file() and meta["compression"] == "file":
            files[i] = f = f.with_name(f"{f.name}.zstd")  # listed by its uncompressed name
        if not f.is_file():
            msg = f"{path / BAG_METADATA}: relative_file_paths: {f.name} does not exist"
            raise BagFormatError(msg)
    return files, str(meta["storage"]), meta["ros_distro"], meta["compression"]


def _lone_db3_mode(part: Any) -> str | None:
    """``"message"`` when a lone storage file's first payload is a zstd frame."""
    first = part.first_payload() if isinstance(part, SqliteStorage) else b""
    return "message" if is_zstd(first) else None


def _merge_channels(parts: list[Any]) -> dict[str, ChannelInfo]:
    out: dict[str, ChannelInfo] = {}
    for part in parts:
        for topic, info in part.channels.items():
            prev = out.get(topic)
            if prev is None:
                out[topic] = info
            else:
                counts = (prev.message_count, info.message_count)
                total = None if None in counts else sum(c or 0 for c in counts)
                out[topic] = ChannelInfo(
                    topic, prev.message_encoding, prev.schema_name, prev.schema_encoding, total
                )
    return out


# --- ROS 1 -----------------------------------------------------------------------
def _bound_chunks(reader: Any, path: Path, limits: Limits) -> None:
    """Check each chunk's declared uncompressed ``size`` against the cap and make its
    decompressor stop there (rosbags inflates a chunk whole, whatever it holds)."""
    from rosbags.rosbag1.reader import Header, RecordType

    for pos, chunk in reader.chunks.items():
        reader.bio.seek(pos)
        header = Header.read(reader.bio, RecordType.CHUNK)
        declared, compression = header.get_uint32("size"), header.get_string("compression")
        check_chunk_size(f"{path}: chunk at byte {pos}", declared, limits)
        where = f"{path}: corrupt ROS 1 bag: chunk at byte {pos}"

        def bounded(data: bytes, w: str = where, c: str = compression, n: int = declared) -> bytes:
            return inflate(w, c, data, n, limits, BagFormatError)

        reader.chunks[pos] = chunk._replace(decompressor=bounded)


class Ros1Bag(_Closing):
    """A ROS 1 bag (v2.0; uncompressed, bz2 or lz4 chunks), read in time order through its
    index, or by scanning its chunks when the index is damaged (``reader_warnings`` says
    so) and for file order (:mod:`~dockrl.datasets.recordings.ros1_scan`); each chunk's
    declared size is capped by ``limits`` before it is inflated."""

    format = "ros1"

    def __init__(self, path: Path, limits: Limits | None = None) -> None:
        from rosbags.rosbag1 import Reader

        self.path = path
        self.limits = limits or Limits()
        self._reader: Any = None
        self._scanned: ScannedBag | None = None
        #: one line per problem the reader worked around (a damaged index)
        self.reader_warnings: list[str] = []
        try:
            with path.open("rb") as fh:
                check_version(path, fh.read(16))
        except OSError as err:
            msg = f"{path}: cannot open: {err.strerror or err}"
            raise BagFormatError(msg) from err
        try:
            reader = Reader(path)
            reader.open()
        except Exception as err:  # rosbags raises ReaderError, AssertionError and others
            self._scan_instead(err)
        else:
            self._reader = reader
            self._bound(reader)
        self.channels = self._channels()
        self._decoders: dict[tuple[str, str], Decoder] = {}
        #: always empty: a ROS 1 bag carries every connection's definition
        self.decoded_with: dict[str, str] = {}
        #: always empty: ROS 1 serialization has no CDR header (it is always little-endian)
        self.cdr_big_endian: dict[str, str] = {}

    def _bound(self, reader: Any) -> None:
        try:
            _bound_chunks(reader, self.path, self.limits)
        except SourceError:
            reader.close()
            raise
        except Exception as err:  # a chunk header rosbags read but we cannot
            reader.close()
            msg = f"{self.path}: not a readable ROS 1 bag: {describe(err)}"
            raise BagFormatError(msg) from err

    def _scan_instead(self, err: Exception) -> None:
        """Read by scanning the chunks after the index failed ``err`` (else the error)."""
        try:
            self._scanned = ScannedBag(self.path, self.limits)
        except BagFormatError:
            msg = f"{self.path}: not a readable ROS 1 bag: {describe(err)}"
            raise BagFormatError(msg) from err
        self.reader_warnings.append(
            f"its index is damaged or inconsistent ({describe(err)}): read by scanning its "
            f"{len(self._scanned.chunks)} chunk(s), as `rosbag reindex` would"
        )

    def _channels(self) -> dict[str, ChannelInfo]:
        if self._reader is not None:
            conns = [(c, int(c.msgcount)) for c in self._reader.connections]
        else:
            assert self._scanned is not None  # one of the two is set by __init__
            counts = self._scanned.counts()
            conns = [(c, counts[i]) for i, c in sorted(self._scanned.connections.items())]
        channels: dict[str, ChannelInfo] = {}
        for conn, n in conns:
            prev = channels.get(conn.topic)
            count = n + (prev.message_count or 0 if prev else 0)
            channels[conn.topic] = ChannelInfo(conn.topic, "ros1", conn.msgtype, "ros1msg", count)
        return channels

    def _decoder(self, conn: Any) -> Decoder:
        key = (conn.msgtype, conn.digest)
        dec = self._decoders.get(key)
        if dec is None:
            where = f"{self.path}: topic {conn.topic}"

            def build(first: bytes) -> Decoder:
                store = store_from_definition(where, conn.msgtype, "msg", conn.msgdef.data)
                deserialize = store.deserialize_ros1
                return lambda data: deserialize(data, conn.msgtype)

            dec = self._decoders[key] = _Lazy(build)
        return dec

    def iter_messages(
        self, topics: Iterable[str], *, order: str = "log_time"
    ) -> Iterator[SourceMessage]:
        """Messages of ``topics`` in time order (through the index, sorted) or as stored
        (``order="file"``: by scanning the chunks)."""
        check_order(self.path, order)
        wanted = set(topics)
        if order == "file" and self._scanned is None:
            self._scanned = ScannedBag(self.path, self.limits)
        if self._scanned is not None:
            conns = [i for i, c in self._scanned.connections.items() if c.topic in wanted]
            it = iter(self._scanned.messages(conns, order=order))
        else:
            chosen = [c for c in self._reader.connections if c.topic in wanted]
            if not chosen:
                return
            it = iter(self._reader.messages(connections=chosen))
        path = str(self.path)
        while True:
            try:
                conn, stamp, data = next(it)
            except StopIteration:
                return
            except SourceError:  # a chunk over the cap or not inflating as it declares
                raise
            except Exception as err:  # corrupt chunk, bad compression, bad record ...
                msg = f"{self.path}: corrupt ROS 1 bag: {describe(err)}"
                raise BagFormatError(msg) from err
            yield SourceMessage(
                path, conn.topic, int(stamp), bytes(data), self._decoder(conn), BagFormatError
            )

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()
            self._reader = None
        if self._scanned is not None:
            self._scanned.close()
            self._scanned = None

"""A ROS 1 bag (v2.0) read record by record, without its index.

rosbags' reader trusts the index at the end of the file (connection and
chunk-info records, per-chunk index data); a bag whose index is damaged or
inconsistent (a 2010 bag's index record saying 278 entries in 5,560 bytes, not
278 x 12) or missing (a recording cut off before the index was written) fails
there although its chunks are intact. :class:`ScannedBag` walks the records
from the bag header on, as ``rosbag reindex`` does: every chunk (one at a time,
decompressed: none / bz2 / lz4, within the ``limits`` size cap), its connection
and message-data records. It also gives the messages in file order (as
stored), which the index cannot (``[episodes] split = "clock_reset"``).

The first pass (at open) counts messages and collects connections and a
per-message (time, chunk, offset) list; messages are then read chunk by chunk,
one chunk decompressed at a time.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from io import BytesIO
from pathlib import Path
from typing import Any, BinaryIO

from dockrl.datasets.recordings.limits import Limits, check_chunk_size, inflate
from dockrl.datasets.recordings.model import describe
from dockrl.errors import BagFormatError, SourceError

MAGIC_V20 = b"#ROSBAG V2.0\n"
MSGDATA, BAGHEADER, CHUNK, CONNECTION = 2, 3, 5, 7


def check_version(path: Path, head: bytes) -> None:
    """BagFormatError for a ROS 1 bag in another format than 2.0 (1.2: ROS before 2010)."""
    if head.startswith(MAGIC_V20) or not head.startswith(b"#ROSBAG V"):
        return
    version = head[len(b"#ROSBAG V") :].split(b"\n", 1)[0].decode("ascii", "replace")
    msg = (
        f"{path}: ROS 1 bag format {version} (rosbag before ROS 1.0, 2010): only format 2.0 "
        "is read; convert it to 2.0 with ROS 1's rosbag tools"
    )
    raise BagFormatError(msg)


class ScannedBag:
    """The chunks, connections and message positions of a ROS 1 bag, found by scanning."""

    def __init__(self, path: Path, limits: Limits) -> None:
        from rosbags.rosbag1.reader import ReaderError

        self.path = path
        self.limits = limits
        self._bio: BinaryIO = path.open("rb")
        self.chunks: list[tuple[int, int, str, int]] = []  # (pos, size, compression, declared)
        self.connections: dict[int, Any] = {}
        self.entries: list[tuple[int, int, int, int]] = []  # (time, chunk, offset, conn)
        try:
            self._scan()
        except SourceError:  # a chunk over the size cap, or not inflating as declared
            self.close()
            raise
        except (ReaderError, KeyError, ValueError, OSError, EOFError) as err:
            self.close()
            msg = f"{path}: not a readable ROS 1 bag, even by scanning its chunks: {describe(err)}"
            raise BagFormatError(msg) from err
        except BaseException:
            self.close()
            raise

    def _scan(self) -> None:
        from rosbags.rosbag1.reader import Header, read_uint32

        bio = self._bio
        check_version(self.path, bio.read(len(MAGIC_V20)))
        Header.read(bio, None)
        bio.seek(read_uint32(bio), os.SEEK_CUR)  # the bag header's padding
        end = os.fstat(bio.fileno()).st_size
        if bio.tell() > end:
            msg = "the bag header is cut off"
            raise EOFError(msg)
        while bio.tell() < end:
            header = Header.read(bio)
            size = read_uint32(bio)
            if bio.tell() + size > end:
                msg = f"record at byte {bio.tell()} is cut off (the file ends before its data)"
                raise EOFError(msg)
            op = header.get_uint8("op")
            if op == CHUNK:
                pos, declared = bio.tell(), header.get_uint32("size")
                check_chunk_size(f"{self.path}: chunk at byte {pos}", declared, self.limits)
                self.chunks.append((pos, size, header.get_string("compression"), declared))
                self._scan_chunk(len(self.chunks) - 1, self.chunk_data(len(self.chunks) - 1))
                bio.seek(pos + size)
                continue
            if op == CONNECTION:
                self._connection(header, BytesIO(bio.read(size)))
                continue
            bio.seek(size, os.SEEK_CUR)

    def chunk_data(self, index: int) -> bytes:
        """Chunk ``index`` decompressed."""
        pos, size, compression, declared = self.chunks[index]
        self._bio.seek(pos)
        data = self._bio.read(size)
        if len(data) != size:
            msg = f"chunk at byte {pos} is cut off ({len(data)} of {size} bytes)"
            raise EOFError(msg)
        where = f"{self.path}: corrupt ROS 1 bag: chunk at byte {pos}"
        return inflate(where, compression, data, declared, self.limits, BagFormatError)

    def _scan_chunk(self, index: int, data: bytes) -> None:
        from rosbags.rosbag1.reader import Header, read_uint32

        chunk = BytesIO(data)
        while chunk.tell() < len(data):
            offset = chunk.tell()
            header = Header.read(chunk)
            size = read_uint32(chunk)
            op = header.get_uint8("op")
            if op == CONNECTION:
                self._connection(header, BytesIO(chunk.read(size)))
            elif op == MSGDATA:
                conn = header.get_uint32("conn")
                self.entries.append((header.get_time("time"), index, offset, conn))
                chunk.seek(size, os.SEEK_CUR)
            else:
                chunk.seek(size, os.SEEK_CUR)

    def _connection(self, header: Any, data: BytesIO) -> None:
        from rosbags.interfaces import (
            Connection,
            ConnectionExtRosbag1,
            MessageDefinition,
            MessageDefinitionFormat,
        )
        from rosbags.rosbag1.reader import Header, normalize
        from rosbags.typesys.msg import normalize_msgtype

        cid = header.get_uint32("conn")
        if cid in self.connections:
            return
        raw = data.read()  # the connection header's fields (the record's data length is theirs)
        fields = Header.read(BytesIO(len(raw).to_bytes(4, "little") + raw))
        self.connections[cid] = Connection(
            cid,
            normalize(header.get_string("topic")),
            normalize_msgtype(fields.get_string("type")),
            MessageDefinition(MessageDefinitionFormat.MSG, fields.get_string("message_definition")),
            fields.get_string("md5sum"),
            0,
            ConnectionExtRosbag1(None, None),
            None,
        )

    def counts(self) -> dict[int, int]:
        """Connection id -> its messages."""
        out: dict[int, int] = dict.fromkeys(self.connections, 0)
        for _, _, _, conn in self.entries:
            out[conn] = out.get(conn, 0) + 1
        return out

    def messages(self, conns: Iterable[int], *, order: str) -> Iterator[tuple[Any, int, bytes]]:
        """(connection, time, data) of ``conns`` by time (``log_time``) or as stored."""
        from rosbags.rosbag1.reader import Header, read_uint32

        wanted = set(conns)
        picked = [e for e in self.entries if e[3] in wanted]
        if order == "log_time":
            picked.sort()  # by time, then as stored
        current, data = -1, BytesIO()
        for time, index, offset, conn in picked:
            if index != current:
                current, data = index, BytesIO(self.chunk_data(index))
            data.seek(offset)
            Header.read(data)
            size = read_uint32(data)
            yield self.connections[conn], time, data.read(size)

    def close(self) -> None:
        """Close the file."""
        self._bio.close()

"""Builders of hostile inputs: decompression bombs and images that claim huge sizes.

Each is built in a few MB of memory (streamed compression), whatever it
inflates to, so the tests can make a 1 GiB bomb without holding 1 GiB.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from pathlib import Path

MCAP_MAGIC = b"\x89MCAP0\r\n"
BLOCK = 1 << 20


def _zeros(n: int) -> Iterator[bytes]:
    block = bytes(BLOCK)
    while n > 0:
        yield block[: min(n, BLOCK)]
        n -= BLOCK


def _compress(compression: str, head: bytes, zeros: int) -> bytes:
    """``head`` followed by ``zeros`` zero bytes, compressed as one zstd / lz4 frame."""
    if compression == "zstd":
        import zstandard

        cobj = zstandard.ZstdCompressor(level=3).compressobj()
        parts = [cobj.compress(head), *(cobj.compress(b) for b in _zeros(zeros)), cobj.flush()]
        return b"".join(parts)
    import lz4.frame

    comp = lz4.frame.LZ4FrameCompressor()
    parts = [comp.begin(), comp.compress(head), *(comp.compress(b) for b in _zeros(zeros))]
    return b"".join([*parts, comp.flush()])


def mcap_bomb(
    path: Path, inflated: int, *, declared: int | None = None, compression: str = "zstd"
) -> Path:
    """An MCAP file (no summary) whose one chunk holds a JSON channel ``/state`` and one
    message of ``inflated`` zero bytes; the chunk declares ``declared`` bytes
    uncompressed (default: the truth)."""
    from mcap.data_stream import RecordBuilder
    from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Schema

    inner = RecordBuilder()
    Schema(id=1, data=b"", encoding="jsonschema", name="State").write(inner)
    Channel(id=1, topic="/state", message_encoding="json", metadata={}, schema_id=1).write(inner)
    head = inner.end()
    msg_head = struct.pack("<BQHIQQ", 0x05, 2 + 4 + 8 + 8 + inflated, 1, 0, 0, 0)
    total = len(head) + len(msg_head) + inflated
    data = _compress(compression, head + msg_head, inflated)
    out = RecordBuilder()
    Header(profile="", library="dockrl-tests").write(out)
    Chunk(
        compression=compression,
        data=data,
        message_end_time=0,
        message_start_time=0,
        uncompressed_crc=0,
        uncompressed_size=total if declared is None else declared,
    ).write(out)
    DataEnd(data_section_crc=0).write(out)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(out)
    path.write_bytes(MCAP_MAGIC + out.end() + MCAP_MAGIC)
    return path


# --- ROS 1 bags ----------------------------------------------------------------------
def _fields(data: bytes, pos: int) -> tuple[dict[bytes, int], int, int]:
    """A ROS 1 record at ``pos``: {field name: offset of its value}, data offset, data length."""
    (hlen,) = struct.unpack_from("<I", data, pos)
    fields: dict[bytes, int] = {}
    p = pos + 4
    while p < pos + 4 + hlen:
        (flen,) = struct.unpack_from("<I", data, p)
        name = data[p + 4 : p + 4 + flen].split(b"=", 1)[0]
        fields[name] = p + 4 + len(name) + 1
        p += 4 + flen
    (dlen,) = struct.unpack_from("<I", data, p)
    return fields, p + 4, dlen


def ros1_bomb(bag: Path, out: Path, extra: int, *, declared: int | None = None) -> Path:
    """``bag`` (lz4, one chunk) with ``extra`` zero bytes appended to its chunk's content
    (the messages stay where the index says); the chunk header declares ``declared``
    bytes uncompressed (default: the truth). The index position is moved to match."""
    import lz4.frame

    data = bytearray(bag.read_bytes())
    start = len(b"#ROSBAG V2.0\n")
    bag_fields, bag_dpos, bag_dlen = _fields(bytes(data), start)
    chunk_pos = bag_dpos + bag_dlen
    fields, dpos, dlen = _fields(bytes(data), chunk_pos)
    assert data[fields[b"compression"] : fields[b"compression"] + 3] == b"lz4"
    content = lz4.frame.decompress(bytes(data[dpos : dpos + dlen]))
    new = _compress("lz4", content, extra)
    size = len(content) + extra if declared is None else declared
    struct.pack_into("<I", data, fields[b"size"], size)
    struct.pack_into("<I", data, dpos - 4, len(new))
    (index_pos,) = struct.unpack_from("<Q", data, bag_fields[b"index_pos"])
    struct.pack_into("<Q", data, bag_fields[b"index_pos"], index_pos + len(new) - dlen)
    out.write_bytes(bytes(data[:dpos]) + new + bytes(data[dpos + dlen :]))
    return out


# --- images ----------------------------------------------------------------------------
def _png_chunk(kind: bytes, body: bytes) -> bytes:
    crc = zlib.crc32(kind + body).to_bytes(4, "big")
    return len(body).to_bytes(4, "big") + kind + body + crc


def png_claiming(width: int, height: int) -> bytes:
    """A well-formed PNG (chunk lengths and CRCs right) whose IHDR claims ``width`` x
    ``height`` RGB pixels; its image data is a few zero rows (a decoder would allocate
    the whole claimed image first)."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    rows = zlib.compress(bytes((1 + 3 * width) * 4))
    return (
        b"\x89PNG\r\n\x1a\n"
        + _png_chunk(b"IHDR", ihdr)
        + _png_chunk(b"IDAT", rows)
        + _png_chunk(b"IEND", b"")
    )


def jpeg_claiming(width: int, height: int) -> bytes:
    """JPEG bytes (SOI, a baseline SOF0 frame header claiming ``width`` x ``height``, EOI)."""
    sof = struct.pack(">BBHBHHB", 0xFF, 0xC0, 11, 8, height, width, 1) + b"\x01\x11\x00"
    return b"\xff\xd8" + sof + b"\xff\xd9"

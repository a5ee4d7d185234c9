"""Bounds on what a recording may make dockrl allocate, checked before allocating.

A recording states sizes before its content: an MCAP chunk's
``uncompressed_size``, a ROS 1 bag chunk's ``size``, an image's width and
height (a PNG's IHDR, a JPEG's SOF marker, a raw image's fields). A hostile
or broken file can claim gigabytes in a few bytes (a 35 KB zstd chunk that
inflates to 1 GiB). :class:`Limits` caps each claim; the defaults are far
above any real recording and the topic map's ``[limits]`` table raises them
(``max_chunk_mb``, ``max_image_megapixels``). A claim over a cap raises
:class:`~dockrl.errors.LimitError` saying what was claimed and which key
raises the cap; the inflaters here also stop at the declared size, so a
chunk that lies about its size cannot inflate further than its claim.

>>> Limits().max_chunk_bytes == 512 * 2**20
True
>>> check_image_size("cam.png", 20000, 20000, Limits())  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
dockrl.errors.LimitError: cam.png: image of 20000x20000 pixels (400.0 megapixels) is over ...
"""

from __future__ import annotations

import bz2
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from dockrl.errors import LimitError, SourceError

#: Default cap on one chunk's declared uncompressed size (MiB).
DEFAULT_MAX_CHUNK_MB = 512
#: Default cap on one image's pixels (millions): 8192 x 8192 is 67.1.
DEFAULT_MAX_IMAGE_MEGAPIXELS = 100
#: Where a user raises the caps (named in every LimitError).
CHUNK_KEY = "[limits] max_chunk_mb"
IMAGE_KEY = "[limits] max_image_megapixels"


@dataclass(frozen=True)
class Limits:
    """The caps (see the module docstring); from the topic map's ``[limits]``."""

    max_chunk_mb: float = DEFAULT_MAX_CHUNK_MB
    max_image_megapixels: float = DEFAULT_MAX_IMAGE_MEGAPIXELS

    @property
    def max_chunk_bytes(self) -> int:
        return int(self.max_chunk_mb * 2**20)

    @property
    def max_image_pixels(self) -> int:
        return int(self.max_image_megapixels * 1e6)


def check_chunk_size(where: str, claimed: int, limits: Limits) -> None:
    """LimitError when a chunk's declared uncompressed size is over the cap."""
    if claimed > limits.max_chunk_bytes:
        msg = (
            f"{where}: declares {claimed / 2**20:.1f} MiB uncompressed, over the limit of"
            f" {limits.max_chunk_mb:g} MiB (not inflated; if the recording is genuine, raise"
            f" {CHUNK_KEY} in the topic map)"
        )
        raise LimitError(msg)


def check_image_size(where: str, width: int, height: int, limits: Limits) -> None:
    """LimitError when an image's declared pixels are over the cap."""
    pixels = width * height
    if pixels > limits.max_image_pixels:
        msg = (
            f"{where}: image of {width}x{height} pixels ({pixels / 1e6:.1f} megapixels) is"
            f" over the limit of {limits.max_image_megapixels:g} (not decoded; if the"
            f" recording is genuine, raise {IMAGE_KEY} in the topic map)"
        )
        raise LimitError(msg)


# --- inflating no further than the declared size -----------------------------------
def _zstd(data: bytes, limit: int) -> bytes:
    import zstandard

    out = bytearray()
    with zstandard.ZstdDecompressor().stream_reader(data) as reader:
        while len(out) <= limit and (block := reader.read(min(1 << 20, limit + 1 - len(out)))):
            out += block
    return bytes(out)


def _lz4(data: bytes, limit: int) -> bytes:
    import lz4.frame

    out: bytes = lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=limit + 1)
    return out


def _bz2(data: bytes, limit: int) -> bytes:
    return bz2.BZ2Decompressor().decompress(data, max_length=limit + 1)


#: compression name (MCAP, ROS 1 bag) -> inflate(data, stop after this many bytes)
INFLATERS: dict[str, Callable[[bytes, int], bytes]] = {
    "zstd": _zstd,
    "lz4": _lz4,
    "bz2": _bz2,
}


def inflate(
    where: str,
    compression: str,
    data: bytes,
    declared: int,
    limits: Limits,
    error: type[SourceError] = SourceError,
) -> bytes:
    """``data`` inflated to exactly ``declared`` bytes (checked against the cap first).

    Data that does not inflate, or inflates to more or less than declared,
    is ``error`` (the reader's corrupt-file class; ``where`` says what it
    is), found without inflating more than one byte past the claim.
    """
    check_chunk_size(where, declared, limits)
    if compression in ("", "none"):
        return data
    inflater = INFLATERS.get(compression)
    if inflater is None:
        msg = f"{where}: unsupported compression {compression!r} (supported: zstd, lz4, bz2)"
        raise error(msg)
    try:
        out = inflater(data, declared)
    except Exception as err:  # each library raises its own error types on corrupt data
        msg = f"{where}: {compression} data does not inflate: {err}"
        raise error(msg) from err
    if len(out) != declared:
        more = "more" if len(out) > declared else f"{len(out)} bytes, less"
        msg = f"{where}: inflates to {more} than the {declared} bytes it declares"
        raise error(msg)
    return out


# --- image headers ------------------------------------------------------------------
def _png_size(data: bytes) -> tuple[int, int] | None:
    if data[:8] != b"\x89PNG\r\n\x1a\n" or data[12:16] != b"IHDR" or len(data) < 24:
        return None
    width, height = struct.unpack(">II", data[16:24])
    return int(width), int(height)


#: JPEG start-of-frame markers (baseline, progressive, lossless, ...: all but C4, C8, CC)
_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def _jpeg_size(data: bytes) -> tuple[int, int] | None:
    if data[:2] != b"\xff\xd8":
        return None
    pos = 2
    while pos + 4 <= len(data):
        if data[pos] != 0xFF:
            return None
        marker = data[pos + 1]
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7 or marker == 0xFF:
            pos += 1 if marker == 0xFF else 2
            continue
        length = int.from_bytes(data[pos + 2 : pos + 4], "big")
        if marker in _SOF and pos + 9 <= len(data):
            height, width = struct.unpack(">HH", data[pos + 5 : pos + 9])
            return int(width), int(height)
        pos += 2 + length
    return None


def encoded_image_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) a PNG or JPEG header declares, else None (not found).

    >>> import struct
    >>> head = b"\\x89PNG\\r\\n\\x1a\\n" + struct.pack(">I", 13)
    >>> ihdr = head + b"IHDR" + struct.pack(">II", 7, 5)
    >>> encoded_image_size(ihdr)
    (7, 5)
    """
    return _png_size(data) or _jpeg_size(data)


def limits_from_table(raw: Any, where: str) -> Limits:
    """:class:`Limits` from a topic map's ``[limits]`` table (positive numbers)."""
    from dockrl.errors import TopicMapError

    if raw is None:
        return Limits()
    if not isinstance(raw, dict):
        msg = f"{where}: limits: expected a table"
        raise TopicMapError(msg)
    known = {"max_chunk_mb", "max_image_megapixels"}
    unknown = sorted(set(raw) - known)
    if unknown:
        msg = f"{where}: limits.{unknown[0]}: unknown key (allowed: {sorted(known)})"
        raise TopicMapError(msg)
    values: dict[str, float] = {}
    for key, value in raw.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            msg = f"{where}: limits.{key}: expected a positive number, got {value!r}"
            raise TopicMapError(msg)
        values[key] = float(value)
    return Limits(**values)

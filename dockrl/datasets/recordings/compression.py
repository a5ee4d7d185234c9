"""rosbag2 compression: zstd per message or per storage file, read without touching the input.

``ros2 bag record --compression-mode message|file --compression-format zstd``
writes one of two layouts, both named in ``metadata.yaml``
(``compression_mode``: ``MESSAGE`` / ``FILE``, any case; ``compression_format``:
``zstd``, the only format rosbag2 ships):

- **message**: each message's payload is one zstd frame inside an ordinary
  storage file (``.db3`` or ``.mcap``); :func:`decompress_message` undoes it
  as the message is read.
- **file**: each storage file is one zstd stream (``x_0.db3.zstd``,
  ``x_0.mcap.zstd``) listed so in ``relative_file_paths``;
  :class:`Decompressed` streams it into a temporary file (memory flat) in a
  scratch directory (ingest's: beside the output; else the system's
  temporary directory), removed on close, so the input is only read.

Without metadata (a lone file) the content says it: a file starting with the
zstd magic is a file-mode storage file (:func:`inner_head` tells which), and
a ``.db3`` whose first message starts with it is message-compressed (a CDR
payload starts with its 2-byte representation id, never ``28 b5``).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from dockrl.datasets.recordings.limits import CHUNK_KEY, Limits, inflate
from dockrl.datasets.recordings.model import describe
from dockrl.errors import BagFormatError, LimitError

#: The first four bytes of every zstd frame (RFC 8878).
ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"
#: compression_mode values (lower case) -> the mode's name here.
MODES = {"": None, "none": None, "message": "message", "file": "file"}
#: compression_format values read.
FORMATS = ("zstd",)


def is_zstd(data: bytes) -> bool:
    """True when ``data`` starts with the zstd frame magic.

    >>> is_zstd(bytes.fromhex("28b52ffd00")), is_zstd(bytes.fromhex("00010000"))
    (True, False)
    """
    return bytes(data[:4]) == ZSTD_MAGIC


def check_compression(path: Path, mode: object, fmt: object) -> str | None:
    """The compression mode of a ``metadata.yaml`` (None, ``message`` or ``file``);
    BagFormatError naming the key for a mode or format this reader does not know."""
    text = "" if mode is None else str(mode).strip().lower()
    if text not in MODES:
        msg = f"{path}: compression_mode: unknown mode {mode!r} (expected none, message or file)"
        raise BagFormatError(msg)
    found = MODES[text]
    if found is not None and str(fmt or "").strip().lower() not in FORMATS:
        msg = f"{path}: compression_format: unsupported format {fmt!r} (supported: zstd)"
        raise BagFormatError(msg)
    return found


def decompress_message(path: str, topic: str, data: bytes, limits: Limits | None = None) -> bytes:
    """One message-mode payload decompressed, within ``limits`` (the chunk cap of
    :mod:`~dockrl.datasets.recordings.limits`): a frame declaring its size is inflated
    to exactly that (checked against the cap first); one without is read to the cap."""
    import zstandard

    limits = limits or Limits()
    where = f"{path}: topic {topic}: zstd message payload"
    try:
        declared = zstandard.frame_content_size(data)
    except zstandard.ZstdError as err:
        msg = f"{path}: topic {topic}: corrupt zstd message payload: {describe(err)}"
        raise BagFormatError(msg) from err
    if declared >= 0:
        return inflate(where, "zstd", data, declared, limits, BagFormatError)
    out = bytearray()
    try:
        with zstandard.ZstdDecompressor().stream_reader(data) as reader:
            while block := reader.read(1 << 20):
                out += block
                if len(out) > limits.max_chunk_bytes:  # no size declared: stop at the cap
                    msg = (
                        f"{where}: declares no size and inflates past the limit of "
                        f"{limits.max_chunk_mb:g} MiB (if the recording is genuine, raise "
                        f"{CHUNK_KEY} in the topic map)"
                    )
                    raise LimitError(msg)
    except zstandard.ZstdError as err:
        msg = f"{path}: topic {topic}: corrupt zstd message payload: {describe(err)}"
        raise BagFormatError(msg) from err
    return bytes(out)


def inner_head(path: Path, size: int = 16) -> bytes:
    """The first ``size`` bytes of the decompressed content of zstd file ``path``."""
    import zstandard

    try:
        with path.open("rb") as fh, zstandard.ZstdDecompressor().stream_reader(fh) as reader:
            return bytes(reader.read(size))
    except zstandard.ZstdError as err:
        msg = f"{path}: corrupt zstd file: {describe(err)}"
        raise BagFormatError(msg) from err
    except OSError as err:
        msg = f"{path}: cannot read: {err.strerror or err}"
        raise BagFormatError(msg) from err


class Decompressed:
    """A file-mode storage file decompressed into a private temporary directory.

    ``path`` is the decompressed copy (named as the input without ``.zstd``);
    :meth:`close` removes it. The temporary directory is an owned
    ``.dockrl-unzstd.tmp-*`` (:mod:`dockrl.io.temporaries`), so one left by a
    killed run is removed by the next.
    """

    def __init__(self, source: Path, scratch: Path | None) -> None:
        import tempfile

        import zstandard

        from dockrl.io.temporaries import make_temp_dir

        parent = Path(scratch) if scratch is not None else Path(tempfile.gettempdir())
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self._dir: Path | None = make_temp_dir(parent, "dockrl-unzstd")
        except OSError as err:
            msg = f"{parent}: cannot make a temporary directory to decompress {source}: {err}"
            raise BagFormatError(msg) from err
        name = source.name[: -len(".zstd")] if source.name.endswith(".zstd") else source.name
        self.path = self._dir / (name if name != source.name else f"{name}.raw")
        try:
            with source.open("rb") as src, self.path.open("wb") as dst:
                zstandard.ZstdDecompressor().copy_stream(src, dst)
        except zstandard.ZstdError as err:
            self.close()
            msg = f"{source}: corrupt zstd file: {describe(err)}"
            raise BagFormatError(msg) from err
        except OSError as err:
            self.close()
            msg = f"{source}: cannot decompress into {self.path.parent}: {err.strerror or err}"
            raise BagFormatError(msg) from err

    def close(self) -> None:
        """Remove the decompressed copy (idempotent)."""
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None


class ClosingWith:
    """A reader that also closes ``extra`` (e.g. a :class:`Decompressed`) on close,
    and reports itself under the input's path rather than the temporary's."""

    def __init__(self, inner: Any, extra: Decompressed, path: Path, compression: str) -> None:
        self._inner = inner
        self._extra = extra
        self.path = path
        self.compression = compression

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)

    def close(self) -> None:
        """Close the reader, then remove the temporary."""
        try:
            self._inner.close()
        finally:
            self._extra.close()

    def __enter__(self) -> Any:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

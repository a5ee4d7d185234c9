"""The size and SHA-256 of a dataset's data and video files (``files`` in the sidecar).

:class:`~dockrl.datasets.lerobot.writer.DatasetWriter` records, when it
finalizes a dataset, every data parquet file and video file it wrote or adopted
as ``{"files": {"data/chunk-000/file-000.parquet": {"size": N, "sha256": HEX},
...}}`` in ``meta/dockrl.json`` (paths relative to the dataset root, ``/``
separated). :func:`check_file` compares a file with its record (the size
first, then the hash) and raises
:class:`~dockrl.errors.DatasetIntegrityError` naming the file; the reader does
it for each data file the first time it opens one, ``dockrl verify`` for all.

>>> import tempfile
>>> path = Path(tempfile.mkdtemp()) / "x.bin"
>>> _ = path.write_bytes(b"abc")
>>> rec = file_record(path)
>>> rec.size, rec.sha256[:12]
(3, 'ba7816bf8f01')
>>> _ = path.write_bytes(b"abd")
>>> check_file(path, rec)  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
dockrl.errors.DatasetIntegrityError: .../x.bin: sha256 a52d159f262b... differs from ...
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dockrl.errors import DatasetError, DatasetIntegrityError

#: Bytes read at a time while hashing (memory stays flat whatever the file size).
BLOCK = 1 << 20
_HEX = re.compile(r"[0-9a-f]{64}")


@dataclass(frozen=True)
class FileRecord:
    """A file's size in bytes and the hex SHA-256 of its content."""

    size: int
    sha256: str

    def to_dict(self) -> dict[str, Any]:
        return {"size": self.size, "sha256": self.sha256}


def file_record(path: Path) -> FileRecord:
    """Size and SHA-256 of ``path``, read in :data:`BLOCK` pieces."""
    digest = hashlib.sha256()
    size = 0
    try:
        with path.open("rb") as fh:
            while block := fh.read(BLOCK):
                digest.update(block)
                size += len(block)
    except OSError as err:
        msg = f"{path}: cannot read: {err.strerror or err}"
        raise DatasetError(msg) from err
    return FileRecord(size, digest.hexdigest())


def check_file(path: Path, record: FileRecord) -> None:
    """Raise :class:`DatasetIntegrityError` when ``path`` is missing or differs from ``record``."""
    try:
        size = path.stat().st_size
    except FileNotFoundError as err:
        msg = f"{path}: missing (recorded in meta/dockrl.json at write time)"
        raise DatasetIntegrityError(msg) from err
    except OSError as err:
        msg = f"{path}: cannot read: {err.strerror or err}"
        raise DatasetError(msg) from err
    if size != record.size:
        msg = (
            f"{path}: {size} bytes, but {record.size} were recorded in meta/dockrl.json at"
            " write time (the file changed since)"
        )
        raise DatasetIntegrityError(msg)
    got = file_record(path).sha256
    if got != record.sha256:
        msg = (
            f"{path}: sha256 {got[:12]}... differs from the one recorded in meta/dockrl.json"
            f" at write time ({record.sha256[:12]}...): the file changed since it was written"
            " (bit rot, a bad copy or an edit)"
        )
        raise DatasetIntegrityError(msg)


def parse_records(raw: Any, where: str) -> dict[str, FileRecord]:
    """The ``files`` object of a sidecar, validated (errors name the entry)."""
    if not isinstance(raw, Mapping):
        msg = f"{where}: expected an object (relative path -> {{size, sha256}})"
        raise DatasetError(msg)
    out: dict[str, FileRecord] = {}
    for rel, entry in raw.items():
        size = entry.get("size") if isinstance(entry, Mapping) else None
        digest = entry.get("sha256") if isinstance(entry, Mapping) else None
        good_size = isinstance(size, int) and not isinstance(size, bool) and size >= 0
        if not good_size or not isinstance(digest, str) or not _HEX.fullmatch(digest):
            msg = f"{where}.{rel}: expected {{size: bytes, sha256: 64 hex digits}}, got {entry!r}"
            raise DatasetError(msg)
        if not isinstance(rel, str) or rel.startswith("/") or ".." in rel.split("/"):
            msg = f"{where}: {rel!r}: not a path inside the dataset"
            raise DatasetError(msg)
        out[rel] = FileRecord(int(size), digest)  # type: ignore[arg-type]
    return out


def records_to_dict(records: Mapping[str, FileRecord]) -> dict[str, Any]:
    """The JSON form of :func:`parse_records`' result (sorted by path)."""
    return {rel: rec.to_dict() for rel, rec in sorted(records.items())}

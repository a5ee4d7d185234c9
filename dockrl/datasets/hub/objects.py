"""The hub's content-addressed object store: ``objects/ab/cdef…`` by sha256.

Objects are written to a temporary file, fsynced, made read-only and moved
into place (:func:`dockrl.io.atomic.rename_into_place`), so an object path either does not exist or
holds the complete content of its name. Reading an object re-hashes it and
raises :class:`~dockrl.errors.HubCorruptError` on a mismatch.
"""

from __future__ import annotations

import hashlib
import os
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from dockrl.errors import HubCorruptError, HubError
from dockrl.io.atomic import rename_into_place

CHUNK = 1 << 20
READ_ONLY = 0o444


def sha256_file(path: Path) -> tuple[str, int]:
    """The sha256 hex digest and size in bytes of a file.

    >>> import tempfile
    >>> p = Path(tempfile.mkdtemp()) / "x"
    >>> _ = p.write_bytes(b"abc")
    >>> sha256_file(p)
    ('ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad', 3)
    """
    digest = hashlib.sha256()
    size = 0
    with path.open("rb") as f:
        while block := f.read(CHUNK):
            digest.update(block)
            size += len(block)
    return digest.hexdigest(), size


def is_sha256(text: str) -> bool:
    """True for a 64-character lowercase hex string.

    >>> is_sha256("a" * 64), is_sha256("A" * 64), is_sha256("ab")
    (True, False, False)
    """
    return len(text) == 64 and all(c in "0123456789abcdef" for c in text)


def _mismatch(path: Path, sha: str, size: int, what: str) -> str:
    return (
        f"{path}: sha256: content hashes to {sha[:12]}… ({size} B), not its name (used by {what})"
    )


@dataclass(frozen=True)
class FileEntry:
    """One file of a revision: its content hash and size."""

    sha256: str
    size: int


class ObjectStore:
    """Files stored once by content under ``root/ab/cdef…``."""

    def __init__(self, root: Path, tmp_dir: Path) -> None:
        self.root = root
        self.tmp_dir = tmp_dir

    def path(self, sha: str) -> Path:
        """Where the object of hash ``sha`` lives (whether or not it exists)."""
        return self.root / sha[:2] / sha[2:]

    def has(self, entry: FileEntry) -> bool:
        """True when an object of this hash and size is stored."""
        try:
            return self.path(entry.sha256).stat().st_size == entry.size
        except OSError:
            return False

    def put(self, src: Path, *, likely_stored: bool = True) -> tuple[FileEntry, bool]:
        """Store the file ``src``; return its entry and whether bytes were written.

        ``likely_stored`` (the file probably is unchanged since the parent
        revision): hash first and skip the copy when the object exists, else
        copy to a temp file while hashing in one pass. Either way the object
        holds exactly the bytes that were hashed.
        """
        if likely_stored:
            sha, size = sha256_file(src)
            entry = FileEntry(sha, size)
            if self.has(entry):
                return entry, False
            return self._copy_in(src, expect=sha)
        return self._copy_in(src, expect=None)

    def _copy_in(self, src: Path, *, expect: str | None) -> tuple[FileEntry, bool]:
        self.tmp_dir.mkdir(parents=True, exist_ok=True)
        tmp = self.tmp_dir / f"{uuid.uuid4().hex}.obj"
        try:
            digest = hashlib.sha256()
            size = 0
            with src.open("rb") as f, tmp.open("wb") as out:
                while block := f.read(CHUNK):
                    digest.update(block)
                    size += len(block)
                    out.write(block)
                out.flush()
                os.fsync(out.fileno())
            sha = digest.hexdigest()
            if expect is not None and sha != expect:
                msg = f"{src}: content: the file changed while it was being committed"
                raise HubError(msg)
            entry = FileEntry(sha, size)
            if self.has(entry):
                return entry, False
            tmp.chmod(READ_ONLY)
            rename_into_place(tmp, self.path(sha))
        finally:
            tmp.unlink(missing_ok=True)
        return entry, True

    def problem(self, entry: FileEntry) -> str | None:
        """Why the object of ``entry`` is bad (missing, wrong content), or None if good."""
        path = self.path(entry.sha256)
        try:
            sha, size = sha256_file(path)
        except FileNotFoundError:
            return f"{path}: object: missing"
        if sha != entry.sha256 or size != entry.size:
            return f"{path}: sha256: content hashes to {sha[:12]}… ({size} B), not its name"
        return None

    def check(self, entry: FileEntry, what: str) -> Path:
        """Re-hash the object of ``entry``; raise HubCorruptError naming ``what`` if bad."""
        problem = self.problem(entry)
        if problem is not None:
            verb = "needed" if problem.endswith("missing") else "used"
            msg = f"{problem} ({verb} by {what})"
            raise HubCorruptError(msg)
        return self.path(entry.sha256)

    def copy_to(self, entry: FileEntry, dest: Path, what: str, *, mode: int) -> None:
        """Copy the object to ``dest`` hashing on the way; HubCorruptError if it is bad."""
        path = self.path(entry.sha256)
        digest = hashlib.sha256()
        size = 0
        try:
            with path.open("rb") as f, dest.open("wb") as out:
                while block := f.read(CHUNK):
                    digest.update(block)
                    size += len(block)
                    out.write(block)
        except FileNotFoundError as err:
            msg = f"{path}: object: missing (needed by {what})"
            raise HubCorruptError(msg) from err
        sha = digest.hexdigest()
        if sha != entry.sha256 or size != entry.size:
            raise HubCorruptError(_mismatch(path, sha, size, what))
        dest.chmod(mode)

    def iter_all(self) -> Iterator[tuple[str, Path]]:
        """Every stored object as (hash, path)."""
        if not self.root.is_dir():
            return
        for sub in sorted(self.root.iterdir()):
            if not sub.is_dir() or len(sub.name) != 2:
                continue
            for obj in sorted(sub.iterdir()):
                yield sub.name + obj.name, obj

"""Writing a file so that it is complete or absent: the one rename-into-place.

Every file dockrl writes whole goes through a temporary beside it (or in a
``tmp_dir`` on the same file system) that is renamed over the target only
once it is written: a reader sees the old file or the new one, never half of
one, and a failed write leaves no temporary behind. :func:`atomic_file` is
the streaming form (a file object), :func:`write_atomic` the one-shot form for
bytes, :func:`rename_into_place` the rename itself for a finished temporary
(a file or a directory) that a caller built some other way. (Replacing a
non-empty directory is :func:`dockrl.io.temporaries.move_into_place`.)

>>> import tempfile
>>> out = Path(tempfile.mkdtemp()) / "sub" / "a.txt"
>>> with atomic_file(out, "w") as fh:
...     _ = fh.write("hello")
>>> out.read_text(), sorted(p.name for p in out.parent.iterdir())
('hello', ['a.txt'])
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any


def temp_path(path: Path, tmp_dir: Path | None = None) -> Path:
    """A fresh temporary name for ``path``: ``.NAME.XXXXXXXX.tmp`` beside it, or in ``tmp_dir``."""
    name = f".{path.name}.{uuid.uuid4().hex[:8]}.tmp"
    return (tmp_dir if tmp_dir is not None else path.parent) / name


def rename_into_place(tmp: Path, dest: Path) -> None:
    """Rename the finished ``tmp`` (a file or an empty-or-absent ``dest``'s directory) to ``dest``.

    The parent of ``dest`` is created; the rename is atomic on one file system.
    """
    dest.parent.mkdir(parents=True, exist_ok=True)
    os.replace(tmp, dest)


@contextmanager
def atomic_file(
    path: str | Path,
    mode: str = "w",
    *,
    tmp_dir: Path | None = None,
    fsync: bool = False,
    file_mode: int | None = None,
    **open_args: Any,
) -> Iterator[IO[Any]]:
    """A file object whose content replaces ``path`` when the block ends without error.

    ``mode`` is ``"w"`` (text, UTF-8 unless ``encoding`` is given) or ``"wb"``;
    ``fsync`` flushes to disk before the rename; ``file_mode`` sets the
    permission bits. On an error the temporary is removed and ``path`` is
    untouched.
    """
    dest = Path(path)
    if "b" not in mode:
        open_args.setdefault("encoding", "utf-8")
    if tmp_dir is None:
        dest.parent.mkdir(parents=True, exist_ok=True)
    else:
        tmp_dir.mkdir(parents=True, exist_ok=True)
    tmp = temp_path(dest, tmp_dir)
    try:
        with tmp.open(mode, **open_args) as fh:
            yield fh
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
        if file_mode is not None:
            tmp.chmod(file_mode)
        rename_into_place(tmp, dest)
    finally:
        tmp.unlink(missing_ok=True)


def write_atomic(
    path: Path, data: bytes, tmp_dir: Path | None = None, *, mode: int = 0o644, fsync: bool = True
) -> None:
    """Write ``data`` to ``path`` via a (by default fsynced) temporary and a rename."""
    with atomic_file(path, "wb", tmp_dir=tmp_dir, fsync=fsync, file_mode=mode) as fh:
        fh.write(data)


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` via a temporary beside it and a rename."""
    with atomic_file(path, "w") as fh:
        fh.write(text)

"""The one overwrite rule of every stage and library writer.

An output (a directory or a file) that exists and is not empty is refused
with :class:`~dockrl.errors.OutputExistsError` unless the caller passes
``overwrite=True`` (``--overwrite`` on the CLI). An empty directory counts as
absent, so ``dockrl run`` (which hands every stage a fresh temporary path)
and callers that create the directory first are not refused.
"""

from __future__ import annotations

from pathlib import Path

from dockrl.errors import OutputExistsError


def is_nonempty(path: Path) -> bool:
    """True for a file, or a directory with at least one entry."""
    if path.is_dir():
        return any(path.iterdir())
    return path.exists()


def refuse_existing(path: str | Path, overwrite: bool) -> Path:
    """``path``, or :class:`OutputExistsError` if it holds something and not ``overwrite``.

    >>> refuse_existing("/nonexistent/out", False)
    PosixPath('/nonexistent/out')
    """
    out = Path(path)
    if not overwrite and is_nonempty(out):
        msg = f"{out}: already exists (pass overwrite=True / --overwrite to replace it)"
        raise OutputExistsError(msg)
    return out

"""The one overwrite rule of every stage and library writer.

An output (a directory or a file) that exists and is not empty is refused
with :class:`~dockrl.errors.OutputExistsError` unless the caller passes
``overwrite=True`` (``--overwrite`` on the CLI). An empty directory counts as
absent, so ``dockrl run`` (which hands every stage a fresh temporary path)
and callers that create the directory first are not refused.

What a writer would replace is also checked for what it must never take with
it (:class:`~dockrl.errors.OutputOverlapError`, one line naming both paths,
before any work): it may not be one of the run's ``inputs`` (recordings, a
source dataset, a spec, the hub; those that exist) or contain one, nor contain the current
directory; ``/`` and the home directory are never an output. Inputs are
resolved through symlinks (where the bytes live); the output's own name is
not (a symlink as the output is replaced, not what it points to).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from dockrl.errors import OutputExistsError, OutputOverlapError


def is_nonempty(path: Path) -> bool:
    """True for a file, or a directory with at least one entry."""
    if path.is_dir():
        return any(path.iterdir())
    return path.exists()


def _where(path: Path) -> Path:
    """``path`` made absolute with its parent resolved (its own name kept as it is)."""
    absolute = Path(os.path.abspath(path))
    if absolute.parent == absolute:
        return absolute  # "/"
    return Path(os.path.realpath(absolute.parent)) / absolute.name


def _within(inner: Path, outer: Path) -> bool:
    return inner == outer or outer in inner.parents


def refuse_overlap(path: str | Path, inputs: Iterable[str | Path] = ()) -> None:
    """:class:`OutputOverlapError` if replacing ``path`` would take an input, the
    current directory, ``/`` or the home directory with it.

    >>> refuse_overlap("/nonexistent/out", ["/nonexistent/recs"])
    """
    out = Path(path)
    target = _where(out)
    for never in (Path("/"), Path.home()):
        if target == Path(os.path.realpath(never)):
            msg = f"{out}: is {never}; dockrl never writes over / or the home directory"
            raise OutputOverlapError(msg)
    cwd = Path(os.path.realpath(Path.cwd()))
    if _within(cwd, target):
        msg = f"{out}: contains the current directory {cwd}; choose another output"
        raise OutputOverlapError(msg)
    for given in inputs:
        if not os.path.lexists(given):
            continue  # nothing there to lose (a preset name, a path not made yet)
        src = Path(os.path.realpath(given))
        if src == target:
            msg = f"{out}: is the input {given}; inputs are never modified"
            raise OutputOverlapError(msg)
        if _within(src, target):
            msg = f"{out}: contains the input {given}; replacing it would delete that input"
            raise OutputOverlapError(msg)


def refuse_existing(
    path: str | Path, overwrite: bool, *, inputs: Iterable[str | Path] = ()
) -> Path:
    """``path``, or :class:`OutputExistsError` if it holds something and not
    ``overwrite``, or :class:`OutputOverlapError` (see :func:`refuse_overlap`).

    >>> refuse_existing("/nonexistent/out", False)
    PosixPath('/nonexistent/out')
    """
    out = Path(path)
    if not overwrite and is_nonempty(out):
        msg = f"{out}: already exists (pass overwrite=True / --overwrite to replace it)"
        raise OutputExistsError(msg)
    refuse_overlap(out, inputs)
    return out

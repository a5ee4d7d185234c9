"""One line for an OSError a user can cause (disk full, name too long, permission
denied, a read-only file system, a fifo or device given as a file).

:func:`os_error_line` turns an :class:`OSError` into ``"PATH: what happened"``;
the path is the one the user named: a writer's temporary (``.NAME.tmp-XXXXXXXX``
beside the target, removed when the write fails) is shown as the target
``NAME`` it was becoming (:func:`shown_path`). :func:`reraise_as` is the
context manager library writers wrap their writes in, so the error is a
:class:`~dockrl.errors.DockrlError` naming their output (:func:`os_errors_as`
decorates a writer's methods with it); the CLI applies :func:`os_error_line` to
any OSError that still escapes.
"""

from __future__ import annotations

import contextlib
import errno
import functools
import os
import re
import stat
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Concatenate, ParamSpec, TypeVar

from dockrl.errors import DockrlError

#: A sharded ingest's shard (``.NAME.shards.tmp-XXXXXXXX/shard-NNN``, or its own
#: temporary ``.shard-NNN.tmp-XXXXXXXX``): part of the dataset ``NAME``.
_SHARD = re.compile(
    r"(?<![^/\s'\"(])\.([^/\s'\"]+)\.shards\.tmp-[0-9a-f]{8}/\.?shard-\d+(\.tmp-[0-9a-f]{8})?"
)
#: A writer's temporary: ``.NAME.tmp-XXXXXXXX`` (:mod:`dockrl.io.temporaries`) or
#: ``.NAME.XXXXXXXX.tmp`` (a file written whole, :mod:`dockrl.io.atomic`).
_TEMPORARY = re.compile(
    r"(?<![^/\s'\"(])\.([^/\s'\"]+?)(?:\.tmp-[0-9A-Za-z_]{6,}|\.[0-9a-f]{8}\.tmp)(?![^/\s'\":)])"
)

#: What a user did, by errno, when the system's own words do not say it.
_HINTS = {
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "disk quota exceeded",
    errno.ENAMETOOLONG: "file name too long",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EROFS: "read-only file system",
}


def shown_path(path: str | os.PathLike[str]) -> str:
    """``path`` (or any text naming paths) with a writer's temporaries shown as the
    target each was becoming (they are removed when the write fails).

    >>> shown_path("/data/.demos.tmp-1a2b3c4d/videos/x.mp4")
    '/data/demos/videos/x.mp4'
    >>> shown_path("/d/.demos.shards.tmp-1a2b3c4d/.shard-001.tmp-00ff00ff/data/f.parquet: x")
    '/d/demos/data/f.parquet: x'
    >>> shown_path("'/data/out/.report.json.0a1b2c3d.tmp': no space")
    "'/data/out/report.json': no space"
    >>> shown_path("/data/demos/meta/info.json")
    '/data/demos/meta/info.json'
    """
    text = _SHARD.sub(lambda m: m.group(1), os.fspath(path))
    return _TEMPORARY.sub(lambda m: m.group(1), text)


def what_it_is(path: Path) -> str | None:
    """``"a fifo"``, ``"a character device"`` ... for a path that exists and is
    neither a regular file nor a directory; else None (no such file: None)."""
    try:
        mode = path.stat().st_mode
    except OSError:
        return None
    for test, name in (
        (stat.S_ISFIFO, "a fifo"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return None


def os_error_line(err: OSError, where: str | os.PathLike[str] | None = None) -> str:
    """``"PATH: what happened"`` for ``err`` (its file name, else ``where``).

    >>> import errno
    >>> os_error_line(OSError(errno.ENOSPC, "No space left on device", "/d/.x.tmp-ab12cd34/f"))
    '/d/x/f: no space left on the device (errno 28, ENOSPC)'
    """
    name = err.filename if err.filename is not None else where
    code = err.errno
    text = _HINTS.get(code) if code is not None else None
    if text is None:
        words = (err.strerror or str(err)).strip()
        text = words.splitlines()[0] if words else type(err).__name__
    if code is not None:
        text += f" (errno {code}, {errno.errorcode.get(code, '?')})"
    return f"{shown_path(name)}: {text}" if name is not None else text


@contextlib.contextmanager
def reraise_as(error: type[DockrlError], where: str | os.PathLike[str]) -> Iterator[None]:
    """Re-raise an OSError inside as ``error`` with :func:`os_error_line` (``where``:
    the output, named when the OSError names no file)."""
    try:
        yield
    except OSError as err:
        raise error(os_error_line(err, where)) from err


P = ParamSpec("P")
R = TypeVar("R")
Method = Callable[Concatenate[Any, P], R]


def os_errors_as(
    error: type[DockrlError], attr: str = "root"
) -> Callable[[Method[P, R]], Method[P, R]]:
    """A method decorator: :func:`reraise_as` ``error`` naming ``self.<attr>``."""

    def decorate(method: Method[P, R]) -> Method[P, R]:
        @functools.wraps(method)
        def wrapper(self: Any, *args: P.args, **kwargs: P.kwargs) -> R:
            try:
                return method(self, *args, **kwargs)
            except OSError as err:  # self.<attr> read now: __init__ sets it first
                where = getattr(self, attr, type(self).__name__)
                raise error(os_error_line(err, where)) from err

        return wrapper  # type: ignore[return-value]  # functools' _Wrapped is the same callable

    return decorate

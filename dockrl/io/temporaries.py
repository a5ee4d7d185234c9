"""Temporary directories beside a target, and the removal of stale ones.

A writer builds ``NAME`` under a hidden sibling ``.NAME.tmp-XXXXXXXX`` and
renames it into place when done; a ``kill -9`` in between leaves that
sibling behind. :func:`make_temp_dir` records its owner inside
(``.dockrl-owner``: pid, host and the process start time, so a reused pid
is not mistaken for the owner) and first removes the siblings whose owner
is gone (:func:`remove_stale`), logging each removal on the ``dockrl``
logger. A temporary without an owner record, or owned by another host, is
left alone: nothing can tell whether it is still being written.
:func:`move_into_place` renames a finished temporary to its target, moving
what was there aside first and removing it only once the new one is in place.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import socket
import uuid
from pathlib import Path

from dockrl.io.jsonio import read_json_or_none

OWNER_FILE = ".dockrl-owner"
log = logging.getLogger("dockrl")


def _start_time(pid: int) -> str | None:
    """The start time of process ``pid`` (clock ticks since boot; Linux), else None."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    # the command name (field 2) may hold spaces; the fields after ")" are fixed
    fields = stat.rsplit(")", 1)[-1].split()
    return fields[19] if len(fields) > 19 else None


def _owner_record() -> dict[str, object]:
    pid = os.getpid()
    return {"pid": pid, "host": socket.gethostname(), "start": _start_time(pid)}


def owner_gone(tmp: Path) -> bool:
    """True when ``tmp`` records an owner on this host that is no longer running."""
    owner = read_json_or_none(tmp / OWNER_FILE)
    try:
        pid = int(owner["pid"])
    except (ValueError, KeyError, TypeError):
        return False  # no (readable) record: cannot tell, keep it
    if owner.get("host") != socket.gethostname():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        pass  # alive, another user's
    recorded = owner.get("start")
    current = _start_time(pid)
    return recorded is not None and current is not None and recorded != current


def remove_stale(parent: Path, name: str) -> list[Path]:
    """Remove ``parent/.NAME.tmp-*`` whose owner is gone; returns what was removed."""
    removed: list[Path] = []
    if not parent.is_dir():
        return removed
    for tmp in sorted(parent.glob(f".{name}.tmp-*")):
        if tmp.is_dir() and not tmp.is_symlink() and owner_gone(tmp):
            shutil.rmtree(tmp, ignore_errors=True)
            if not tmp.exists():
                log.warning("removed a stale temporary %s (its writer is gone)", tmp)
                removed.append(tmp)
    return removed


def make_temp_dir(parent: Path, name: str) -> Path:
    """Create ``parent/.NAME.tmp-XXXXXXXX`` owned by this process (stale siblings removed)."""
    parent.mkdir(parents=True, exist_ok=True)
    remove_stale(parent, name)
    tmp = parent / f".{name}.tmp-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    (tmp / OWNER_FILE).write_text(json.dumps(_owner_record()))
    return tmp


def release(tmp: Path) -> None:
    """Drop the owner record (call just before renaming ``tmp`` into place)."""
    (tmp / OWNER_FILE).unlink(missing_ok=True)


def move_into_place(tmp: Path, dest: Path) -> None:
    """Rename the finished ``tmp`` to ``dest``, replacing whatever ``dest`` is.

    The old ``dest`` is renamed to a hidden ``.NAME.old-XXXXXXXX`` sibling
    first and removed after the rename; if the rename fails it is put back,
    so ``dest`` is always the old or the new one.
    """
    release(tmp)
    old: Path | None = None
    if dest.exists() or dest.is_symlink():
        old = dest.parent / f".{dest.name}.old-{uuid.uuid4().hex[:8]}"
        os.replace(dest, old)
    try:
        os.replace(tmp, dest)
    except OSError:
        if old is not None:
            os.replace(old, dest)
        raise
    if old is not None:
        if old.is_dir() and not old.is_symlink():
            shutil.rmtree(old, ignore_errors=True)
        else:
            old.unlink(missing_ok=True)

"""The hub's writer lock: one ``fcntl.flock`` on ``<hub>/lock``.

The kernel releases a ``flock`` when its holder dies (even by ``kill -9``),
so a crashed committer never leaves a stale lock behind. The lock is
re-entrant within one :class:`HubLock` object (a commit may materialize).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import time
from pathlib import Path

from dockrl.errors import HubLockError

#: Seconds between attempts to take a busy lock.
POLL_INTERVAL = 0.02


class HubLock:
    """An exclusive, re-entrant, timeout-bounded lock on a file.

    >>> import tempfile
    >>> d = tempfile.mkdtemp()
    >>> lock = HubLock(Path(d) / "lock", timeout=1.0)
    >>> with lock, lock:
    ...     lock.held
    True
    >>> lock.held
    False
    """

    def __init__(self, path: Path, *, timeout: float) -> None:
        self.path = path
        self.timeout = timeout
        self._fd: int | None = None
        self._depth = 0

    @property
    def held(self) -> bool:
        """True while this object holds the lock."""
        return self._depth > 0

    @property
    def depth(self) -> int:
        """How many nested ``with`` blocks hold the lock (0 when free)."""
        return self._depth

    def _holder(self) -> str:
        try:
            text = self.path.read_text(encoding="utf-8").strip()
        except OSError:
            return "unknown"
        return f"pid {text}" if text else "unknown"

    def acquire(self) -> None:
        """Take the lock, waiting up to ``timeout`` seconds; raise HubLockError after."""
        if self._depth:
            self._depth += 1
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        deadline = time.monotonic() + self.timeout
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    os.close(fd)
                    msg = (
                        f"{self.path}: lock: held by another process ({self._holder()}) "
                        f"for more than {self.timeout:g}s"
                    )
                    raise HubLockError(msg) from None
                time.sleep(POLL_INTERVAL)
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        self._fd = fd
        self._depth = 1

    def release(self) -> None:
        """Release one level of the lock; the file lock goes with the last one."""
        if not self._depth:
            return
        self._depth -= 1
        if self._depth == 0 and self._fd is not None:
            fd, self._fd = self._fd, None
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)

    def __enter__(self) -> HubLock:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

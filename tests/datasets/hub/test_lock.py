"""The hub writer lock (fcntl.flock, re-entrant, bounded wait)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dockrl.datasets.hub.lock import HubLock
from dockrl.errors import HubLockError


def test_second_holder_times_out_naming_the_holder(tmp_path: Path) -> None:
    path = tmp_path / "lock"
    with HubLock(path, timeout=1.0) as first:
        assert first.depth == 1 and path.read_text() == str(os.getpid())
        t0 = time.monotonic()
        with pytest.raises(
            HubLockError,
            match=rf"lock: lock: held by another process \(pid {os.getpid()}\) for more than 0.1s",
        ):
            HubLock(path, timeout=0.1).acquire()
        assert 0.1 <= time.monotonic() - t0 < 2
    with HubLock(path, timeout=0.1) as again:
        assert again.held


def test_lock_is_reentrant_and_released_by_the_last_exit(tmp_path: Path) -> None:
    lock = HubLock(tmp_path / "lock", timeout=0.1)
    with lock:
        with lock:
            assert lock.depth == 2
        assert lock.depth == 1
        with pytest.raises(HubLockError):
            HubLock(tmp_path / "lock", timeout=0.05).acquire()
    assert not lock.held
    HubLock(tmp_path / "lock", timeout=0.05).acquire()


def test_the_kernel_releases_the_lock_of_a_killed_process(tmp_path: Path) -> None:
    path = tmp_path / "lock"
    code = (
        "import sys, time; from pathlib import Path; from dockrl.datasets.hub.lock import HubLock\n"
        f"l = HubLock(Path({str(path)!r}), timeout=5); l.acquire()\n"
        "print('held', flush=True); time.sleep(60)"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    with pytest.raises(HubLockError, match=rf"pid {proc.pid}"):
        HubLock(path, timeout=0.1).acquire()
    proc.kill()
    proc.wait(timeout=10)
    with HubLock(path, timeout=2.0) as lock:
        assert lock.held

"""Shared fixtures. Interop tests run the real lerobot in its own venv."""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).resolve().parent / "fixtures"


def lerobot_python() -> str | None:
    """Path of the python that has lerobot 0.4.4, or None.

    ``DOCKRL_LEROBOT_PYTHON`` wins; else ``.venv-lerobot`` in the repo root
    (what ``scripts/setup-lerobot-env.sh`` builds).
    """
    env = os.environ.get("DOCKRL_LEROBOT_PYTHON")
    if env:
        return env
    local = ROOT / ".venv-lerobot" / "bin" / "python"
    return str(local) if local.exists() else None


@pytest.fixture(scope="session")
def lerobot_py() -> str:
    """The lerobot interpreter; skip without it, fail in CI (DOCKRL_REQUIRE_INTEROP=1)."""
    py = lerobot_python()
    if py is None or shutil.which(py) is None:
        if os.environ.get("DOCKRL_REQUIRE_INTEROP") == "1":
            pytest.fail("DOCKRL_REQUIRE_INTEROP=1 but no lerobot environment was found")
        pytest.skip("no lerobot environment (run scripts/setup-lerobot-env.sh)")
    return py


@pytest.fixture(scope="session")
def fixtures_dir() -> Path:
    return FIXTURES


def real_recordings_dir() -> Path | None:
    """The third-party corpus (read in place, never copied into the repository).

    ``DOCKRL_REAL_RECORDINGS`` wins when set; else the nearest ``shared/real-recordings``
    beside the repository or one of its ancestors (a checkout in a folder of worktrees
    finds the same corpus as the main one). Only a folder holding SOURCES.md counts;
    None when there is none.
    """
    return find_corpus(ROOT, os.environ.get("DOCKRL_REAL_RECORDINGS"))


def find_corpus(root: Path, env: str | None) -> Path | None:
    """:func:`real_recordings_dir` for a repository at ``root`` and that variable's value."""
    candidates = [Path(env)] if env else []
    candidates += [up / "shared" / "real-recordings" for up in root.parents]
    return next((c for c in candidates if (c / "SOURCES.md").is_file()), None)


@pytest.fixture(scope="session")
def corpus() -> Path:
    """The real-recordings corpus; skip without it, fail in CI (DOCKRL_REQUIRE_CORPUS=1)."""
    found = real_recordings_dir()
    if found is None:
        if os.environ.get("DOCKRL_REQUIRE_CORPUS") == "1":
            pytest.fail("DOCKRL_REQUIRE_CORPUS=1 but no real-recordings corpus was found")
        pytest.skip("no real-recordings corpus (set DOCKRL_REAL_RECORDINGS)")
    return found


#: Flags for Debian's chromium under playwright (no downloads, no network, fresh profile).
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


@pytest.fixture(scope="session")
def chromium_executable() -> str:
    """The system chromium (Debian's package) and playwright; skip without, fail in CI.

    ``DOCKRL_REQUIRE_BROWSER=1`` (set by .ci/run) turns the skip into a failure.
    """
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        exe = None
    if exe is None:
        if os.environ.get("DOCKRL_REQUIRE_BROWSER") == "1":
            pytest.fail("DOCKRL_REQUIRE_BROWSER=1 but chromium or playwright is missing")
        pytest.skip("no chromium + playwright (apt-get install chromium; pip install playwright)")
    return exe


@pytest.fixture
def browser_page(chromium_executable: str, tmp_path_factory: pytest.TempPathFactory) -> Any:
    """A fresh headless chromium page (1280 x 900) recording console errors in ``page.errors``."""
    from playwright.sync_api import sync_playwright

    profile = tmp_path_factory.mktemp("chromium-profile")
    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(profile),
            executable_path=chromium_executable,
            headless=True,
            args=CHROMIUM_ARGS,
            viewport={"width": 1280, "height": 900},
        )
        try:
            page = ctx.new_page()
            errors: list[str] = []
            page.on(
                "console",
                lambda m: errors.append(m.text) if m.type in ("error", "warning") else None,
            )
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.errors = errors
            yield page
        finally:
            ctx.close()


#: ``ray.init`` calls of this session, counted from the first use of ``ray_session``
#: (each is a local instance's start or a connection: seconds). More than one fails the
#: session; the count is printed in the summary.
RAY_STARTS: list[str] = []


def _count_ray_inits(ray: Any) -> Callable[[], None]:
    """Make ``ray.init`` count its calls in :data:`RAY_STARTS`; returns the undo."""
    real = ray.init

    def counting(*args: Any, **kwargs: Any) -> Any:
        RAY_STARTS.append(str(kwargs.get("address") or "local"))
        return real(*args, **kwargs)

    ray.init = counting

    def undo() -> None:
        ray.init = real

    return undo


@pytest.fixture(scope="session")
def _shared_ray() -> Any:
    """The session's one local Ray instance (2 CPUs): started on first use by a
    ``RayExecutor`` (which owns it), shut down at the end of the session."""
    if os.environ.get("DOCKRL_REQUIRE_INTEROP") == "1":  # CI installs the ray extra
        import ray
    else:
        ray = pytest.importorskip("ray")
    from dockrl.executors import RayExecutor

    if ray.is_initialized():
        RAY_STARTS.append("before ray_session")  # a test started Ray without the fixture
    undo = _count_ray_inits(ray)
    owner = RayExecutor(workers=2)
    yield ray
    owner.close()
    undo()


@pytest.fixture
def ray_session(_shared_ray: Any) -> Any:
    """The shared Ray instance, for every test that runs Ray tasks.

    Starting Ray takes seconds, so it starts once a session: executors built inside a
    test find it running and leave it alone (their ``close`` does not shut it down). A
    test that shut it down would force a second start; the next user fails instead.
    """
    if not _shared_ray.is_initialized():
        pytest.fail("ray_session: the shared Ray instance was shut down by an earlier test")
    return _shared_ray


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    """More than one Ray start in a session fails it (see :data:`RAY_STARTS`)."""
    if len(RAY_STARTS) > 1 and exitstatus == pytest.ExitCode.OK:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_terminal_summary(terminalreporter: Any) -> None:
    if RAY_STARTS:
        verdict = "" if len(RAY_STARTS) == 1 else " (more than one: the session fails)"
        terminalreporter.write_line(
            f"ray: {len(RAY_STARTS)} start(s) in this session: {RAY_STARTS}{verdict}"
        )

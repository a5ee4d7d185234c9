"""Shared fixtures. Interop tests run the real lerobot in its own venv."""

from __future__ import annotations

import os
import shutil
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


@pytest.fixture(scope="session")
def _ray_owners() -> Any:
    """The Ray instances the session started (closed at its end)."""
    owners: list[Any] = []
    yield owners
    for owner in owners:
        owner.close()


@pytest.fixture
def ray_session(_ray_owners: list[Any]) -> Any:
    """One local Ray instance (2 CPUs) shared by the tests of the Ray executor's results.

    Starting Ray takes seconds; executors built inside a test find it running and leave
    it alone. A test of the executor's own start and shutdown runs without it (and shuts
    it down first); the next user starts it again.
    """
    if os.environ.get("DOCKRL_REQUIRE_INTEROP") == "1":  # CI installs the ray extra
        import ray
    else:
        ray = pytest.importorskip("ray")
    if not ray.is_initialized():
        from dockrl.executors import RayExecutor

        _ray_owners.append(RayExecutor(workers=2))
    return ray

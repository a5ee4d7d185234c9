"""Shared fixtures. Interop tests run the real lerobot in its own venv."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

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

    ``DOCKRL_REAL_RECORDINGS`` wins; else ``<repo>/../shared/real-recordings``;
    else ``/work/shared/real-recordings``. None when none holds SOURCES.md.
    """
    env = os.environ.get("DOCKRL_REAL_RECORDINGS")
    candidates = [Path(env)] if env else []
    candidates += [ROOT.parent / "shared" / "real-recordings", Path("/work/shared/real-recordings")]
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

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

"""Run the lerobot probe (tests/interop_scripts/lerobot_probe.py) on a batch of jobs.

One subprocess under the lerobot venv's python for all jobs, so torch is
imported once; shared by every interop test.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

PROBE = Path(__file__).resolve().parent / "interop_scripts" / "lerobot_probe.py"


def run_probe_batch(
    lerobot_py: str, jobs: list[list[str]], workdir: Path, *, timeout: float = 600
) -> None:
    """Write ``jobs`` to ``workdir/jobs.json`` and run them offline; fail the test on error."""
    jobs_file = workdir / "jobs.json"
    jobs_file.write_text(json.dumps(jobs))
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_HOME": str(workdir / "hf-home")}
    proc = subprocess.run(
        [lerobot_py, str(PROBE), "batch", str(jobs_file)],
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
        check=False,
    )
    if proc.returncode != 0:
        pytest.fail(f"lerobot probe failed:\n{proc.stderr[-4000:]}")

"""bench/geometry_study.py: pooled rates and paired differences from sweep results."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _rows(name: str, values: list[float], rates: dict[float, list[float]]) -> list[dict]:
    return [
        {name: v, "seed": s, "success": r, "false_positive": 1 - r, "episodes": 200}
        for v in values
        for s, r in enumerate(rates[v])
    ]


def _write(path: Path, name: str, values: list[float], rates: dict[float, list[float]]) -> Path:
    path.mkdir()
    data = {"params": {"env": "dock-backward"}, "grid": {name: values}}
    data["rows"] = _rows(name, values, rates)
    (path / "results.json").write_text(json.dumps(data))
    return path


def test_the_default_station_is_the_baseline_of_every_parameter(tmp_path: Path) -> None:
    spacing = _write(
        tmp_path / "spacing",
        "marker_spacing",
        [0.07, 0.10],
        {0.07: [0.4, 0.3, 0.5], 0.10: [0.1, 0.2, 0.2]},
    )
    offset = _write(tmp_path / "offset", "marker_offset_y", [0.015], {0.015: [0.3, 0.3, 0.3]})
    run = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "geometry_study.py"), str(spacing), str(offset)],
        capture_output=True,
        text=True,
        check=True,
    )
    got = json.loads(run.stdout.strip().splitlines()[-1])
    assert got["default"]["success"]["count"] == 240 and got["default"]["success"]["trials"] == 600
    wide = got["params"]["marker_spacing"]["0.1"]["success"]
    assert wide["rate"] == pytest.approx(0.5 / 3)
    assert wide["diff_vs_default"]["mean"] == pytest.approx(-0.7 / 3)
    # the offset sweep has no default cell of its own: it is paired with the spacing sweep's
    off = got["params"]["marker_offset_y"]["0.015"]["false_positive"]["diff_vs_default"]
    assert off["mean"] == pytest.approx(0.1) and off["n"] == 3  # 0.7 - (0.6, 0.7, 0.5)
    assert "| marker_offset_y | 0.015 |" in run.stdout

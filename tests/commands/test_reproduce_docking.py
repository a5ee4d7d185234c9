"""Tests of ``dockrl reproduce table2|table3``."""

from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from dockrl.cli import app


def test_reproduce_table3_prints_table_and_writes_json(tmp_path: Path) -> None:
    res = CliRunner().invoke(
        app,
        ["reproduce", "table3", "--demos", "2", "--test-trials", "2", "--seed", "3",
         "--json", str(tmp_path / "t3.json")],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    doc = json.loads((tmp_path / "t3.json").read_text())
    assert set(doc) >= {"single", "gaussian", "paper", "demos", "protocol"}
    for arm in ("single", "gaussian"):
        s = doc[arm]
        assert {"episodes", "success", "false_positive", "aborted", "mean_steps_success",
                "std_steps_success"} <= set(s)  # fmt: skip
        assert s["episodes"] == 2
        assert f"dockrl {arm:<15}{s['success']:>6}/2" in res.output
    assert "paper single              13/25" in res.output
    assert doc["paper"]["gaussian"]["mean_steps_success"] == 13.70


def test_reproduce_table2_is_listed() -> None:
    res = CliRunner().invoke(app, ["reproduce", "--help"])
    assert res.exit_code == 0
    assert "table2" in res.output and "table3" in res.output

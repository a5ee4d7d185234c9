"""Tests of the Table 2 / 3 wiring (a reduced protocol through the real stages)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dockrl.errors import PipelineError
from dockrl.experiments.table23 import PROTOCOLS, format_table, reproduce_docking


def test_table3_reduced_protocol_keeps_artifacts(tmp_path: Path) -> None:
    res = reproduce_docking("table3", demos=2, test_trials=3, seed=1, workdir=tmp_path / "w")
    doc = res.to_dict()
    assert doc["table"] == "table3" and doc["protocol"]["test_trials"] == 3
    assert res.workdir == tmp_path / "w" and doc["work_dir"] == str(tmp_path / "w")  # file key
    for arm in ("single", "gaussian"):
        s = doc[arm]
        assert s["episodes"] == 3
        assert s["success"] + s["false_positive"] + s["aborted"] == 3
        assert s["env"] == "dockrl/DockForward-v0"
        saved = json.loads((tmp_path / "w" / f"eval-{arm}" / "summary.json").read_text())
        assert saved["success"] == s["success"]
        assert (tmp_path / "w" / f"policy-{arm}" / "config.json").exists()
    assert doc["demos"]["kept"] == 2
    assert len(list((tmp_path / "w" / "mcap").glob("*.mcap"))) == 2
    cfg = json.loads((tmp_path / "w" / "policy-single" / "config.json").read_text())
    assert cfg["training"]["trials"] == 300 and cfg["training"]["episodes"] == 2
    # both arms were tested from the same start poses
    a = (tmp_path / "w" / "eval-single" / "trajectories.jsonl").read_text().splitlines()
    b = (tmp_path / "w" / "eval-gaussian" / "trajectories.jsonl").read_text().splitlines()
    assert [json.loads(x)["start"] for x in a] == [json.loads(x)["start"] for x in b]
    lines = format_table(res)
    assert lines[0].startswith("Table 3") and "paper gaussian            23/25" in lines[4]
    assert f"dockrl single {doc['single']['success']:>14}/3" in lines[3]


def test_table2_temporary_workdir_is_removed() -> None:
    res = reproduce_docking("table2", demos=2, test_trials=2, seed=0)
    assert res.workdir is None and res.to_dict()["work_dir"] is None
    assert res.to_dict()["gaussian"]["episodes"] == 2
    assert res.protocol is PROTOCOLS["table2"]


def test_bad_arguments() -> None:
    with pytest.raises(PipelineError, match=r"reproduce: table: unknown table 'table9'"):
        reproduce_docking("table9")
    with pytest.raises(PipelineError, match=r"reproduce table2: test_trials: must be >= 1"):
        reproduce_docking("table2", test_trials=0)
    with pytest.raises(PipelineError, match=r"reproduce table3: demos: must be >= 1"):
        reproduce_docking("table3", demos=0)


def test_operator_noise_reaches_the_demonstrations() -> None:
    res = reproduce_docking("table3", demos=2, test_trials=1, seed=0, operator_noise=0.0)
    assert res.demos["suboptimal_actions"] == 0
    noisy = reproduce_docking("table3", demos=2, test_trials=1, seed=0, operator_noise=0.5)
    assert noisy.demos["suboptimal_actions"] > 0

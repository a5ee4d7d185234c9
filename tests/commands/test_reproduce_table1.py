"""``dockrl reproduce table1`` through the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from dockrl.cli import app


def test_reproduce_table1_json(tmp_path: Path) -> None:
    path = tmp_path / "t1.json"
    args = ["reproduce", "table1", "--seeds", "2", "--trials", "60", "--n-test", "30"]
    res = CliRunner().invoke(app, [*args, "--json", str(path), "--workdir", str(tmp_path / "w")])
    assert res.exit_code == 0, res.output
    assert "Single".lower() in res.output.lower() and "86.74" in res.output
    out = json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    assert out["paper"]["random"]["std"] is None  # the paper gives none: null, not NaN
    for key in ("single", "gaussian", "teleop", "random"):
        assert set(out[key]) >= {"mean_steps", "std", "ci95"}
    assert out["gaussian"]["mean_steps"] < out["random"]["mean_steps"]
    assert out["single"]["mode"] == "greedy-random"
    assert len(out["gaussian"]["per_seed_mean_steps"]) == 2
    assert (tmp_path / "w" / "gridworld-teleop" / "meta" / "info.json").exists()


def test_reproduce_table1_bad_goal(capsys) -> None:
    import pytest

    from dockrl.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "table1", "--goal", "30,30", "--seeds", "1"])
    assert exc.value.code == 1
    out = capsys.readouterr()
    assert out.out == ""  # no table printed
    assert out.err.startswith("dockrl: error: ") and "goal" in out.err and out.err.count("\n") == 1

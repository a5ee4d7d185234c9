"""``dockrl train`` through the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from dockrl.cli import app
from dockrl.experiments.table1 import Table1Config, write_teleop_dataset
from dockrl.training.policy import Policy


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_teleop_dataset(tmp_path_factory.mktemp("cli") / "grid", Table1Config())


def test_train_command_writes_policy(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "policy"
    args = ["train", str(dataset), "--out", str(out), "--activation", "single", "--trials", "30"]
    res = CliRunner().invoke(app, [*args, "--order", "shuffled", "--seed", "4"])
    assert res.exit_code == 0, res.output
    assert f"policy: {out}" in res.output and "fields.png" in res.output
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["activation"]["kind"] == "single"
    assert cfg["training"]["order"] == "shuffled" and cfg["training"]["seed"] == 4
    pol = Policy.load(out)
    assert pol.act(np.array([12.0, 5.0])) == 0  # UP along the central path
    assert (out / "fields.png").stat().st_size > 1000


def test_train_command_sigma_per_variable(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "p2"
    res = CliRunner().invoke(
        app, ["train", str(dataset), "--out", str(out), "--sigma", "0.85,1.5", "--trials", "3"]
    )
    assert res.exit_code == 0, res.output
    assert json.loads((out / "config.json").read_text())["activation"]["sigma"] == [0.85, 1.5]


def test_train_command_bad_input(
    dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from dockrl.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["train", str(dataset), "--out", str(tmp_path / "x"), "--sigma", "abc"])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert err.startswith("dockrl: error: ") and "--sigma: expected numbers" in err
    assert err.count("\n") == 1 and not (tmp_path / "x").exists()  # one line, nothing written
    with pytest.raises(SystemExit) as exc:
        main(["train", str(tmp_path / "missing"), "--out", str(tmp_path / "y")])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert "missing" in err and err.count("\n") == 1 and not (tmp_path / "y").exists()

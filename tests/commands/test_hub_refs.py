"""Stage commands read ``org/name[@rev]`` hub references as well as directories."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from dockrl.cli import app, main
from dockrl.datasets.hub.store import Hub
from dockrl.datasets.lerobot.reader import DatasetReader
from tests.pipeline.stages.discretize_support import forward_dataset, ramp


def test_discretize_and_train_take_hub_refs(tmp_path: Path, monkeypatch) -> None:
    hub_root = tmp_path / "hub"
    monkeypatch.setenv("DOCKRL_HUB", str(hub_root))
    raw = forward_dataset(
        tmp_path / "raw",
        [ramp(6, 0), ramp(7, 1)],
        images=False,
        action_names=["F", "B", "L", "R", "TL", "TR"],
    )
    rev = Hub(hub_root).commit("lab/forward", raw, message="raw demos")
    runner = CliRunner()
    res = runner.invoke(
        app,
        [
            "discretize",
            f"lab/forward@{rev.id[:10]}",
            "--spec",
            "dock-forward",
            "--out",
            str(tmp_path / "disc"),
            "--no-coverage",
        ],
        catch_exceptions=False,
    )
    assert res.exit_code == 0, res.output
    assert DatasetReader(tmp_path / "disc").num_episodes == 2
    Hub(hub_root).commit("lab/forward-disc", tmp_path / "disc", message="discretized")
    res = runner.invoke(
        app,
        ["train", "lab/forward-disc@main", "--out", str(tmp_path / "pol"), "--trials", "5"],
        catch_exceptions=False,
    )
    assert res.exit_code == 0, res.output
    cfg = json.loads((tmp_path / "pol" / "config.json").read_text())
    assert cfg["actions"] == ["F", "B", "L", "R", "TL", "TR"]


def test_unknown_hub_ref_is_one_line_error(tmp_path: Path, monkeypatch, capsys) -> None:
    monkeypatch.setenv("DOCKRL_HUB", str(tmp_path / "hub"))
    with pytest.raises(SystemExit) as exc:
        main(["train", "lab/nothing@main", "--out", str(tmp_path / "pol")])
    assert exc.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("dockrl: error:") and "lab/nothing" in err[0]
    assert not (tmp_path / "pol").exists()

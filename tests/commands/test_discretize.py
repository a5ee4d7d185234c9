"""CLI tests of ``dockrl discretize`` and ``dockrl coverage`` (click CliRunner)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from dockrl.cli import app, main
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.spec.discretizer import load_preset
from dockrl.errors import SpecError
from tests.pipeline.stages.discretize_support import forward_dataset, ramp


def test_discretize_command_writes_dataset_and_coverage(tmp_path: Path) -> None:
    src = forward_dataset(tmp_path / "raw", [ramp(5), ramp(4, 1)], images=False)
    out = tmp_path / "disc"
    result = CliRunner().invoke(
        app, ["discretize", str(src), "--spec", "dock-forward", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    assert f"dataset: {out} (2 episodes, 9 frames, 0 frame(s) dropped)" in result.output
    assert f"coverage: {tmp_path / 'disc.coverage'}" in result.output
    reader = DatasetReader(out)
    bins = np.concatenate([e.frames["observation.state_bins"] for e in reader.iter_episodes()])
    disc = load_preset("dock-forward").discretizer
    np.testing.assert_array_equal(bins, disc.transform(np.concatenate([ramp(5), ramp(4, 1)]))[0])
    cov = json.loads((tmp_path / "disc.coverage" / "coverage.json").read_text())
    assert cov["n_frames"] == 9


def test_discretize_command_with_spec_file(tmp_path: Path) -> None:
    src = forward_dataset(tmp_path / "raw", [ramp(3)], images=False)
    spec = tmp_path / "spec.toml"
    spec.write_text(
        '[[variables]]\nname = "d"\nrange = [10, 50]\nbins = 4\n'
        '[actions]\nnames = ["F", "B", "L", "R", "TL", "TR"]\n',
        encoding="utf-8",
    )
    out = tmp_path / "disc"
    result = CliRunner().invoke(
        app, ["discretize", str(src), "--spec", str(spec), "--out", str(out), "--no-coverage"]
    )
    assert result.exit_code == 0, result.output
    bins = DatasetReader(out).episode(0).frames["observation.state_bins"]
    assert bins[:, 0].tolist() == [3, 3, 2]  # 44, 41.5, 39 in 10 cm bins from 10
    assert not (tmp_path / "disc.coverage").exists()


def test_discretize_command_bad_spec_is_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = forward_dataset(tmp_path / "raw", [ramp(3)], images=False)
    spec = tmp_path / "bad.toml"
    spec.write_text('[[variables]]\nname = "d"\nrange = [5, 1]\nbins = 4\n', encoding="utf-8")
    result = CliRunner().invoke(app, ["discretize", str(src), "--spec", str(spec), "--out", "x"])
    assert isinstance(result.exception, SpecError)
    with pytest.raises(SystemExit) as exc:
        main(["discretize", str(src), "--spec", str(spec), "--out", str(tmp_path / "o")])
    assert exc.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "bad.toml: variables[0]: range: needs lo < hi" in err[0]
    assert not (tmp_path / "o").exists()


def test_coverage_command(tmp_path: Path) -> None:
    src = forward_dataset(tmp_path / "raw", [ramp(4)], images=False)
    out = tmp_path / "cov"
    result = CliRunner().invoke(
        app, ["coverage", str(src), "--out", str(out), "--spec", "dock-forward"]
    )
    assert result.exit_code == 0, result.output
    # 2475 = the paper's 14 x 14 x 10 plus one absent value per variable
    assert "coverage: 4 / 2475 states (0.16%) over 4 frames" in result.output
    assert json.loads((out / "coverage.json").read_text())["cells_visited"] == 4
    assert (out / "coverage.png").stat().st_size > 1000

"""CLI tests of ``dockrl augment`` (click CliRunner)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from click.testing import CliRunner

from dockrl.cli import app
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.errors import NotDiscretizedError
from dockrl.pipeline.stages.discretize import discretize_dataset
from tests.pipeline.stages.discretize_support import forward_dataset, ramp, tree_hashes


def test_augment_command(tmp_path: Path) -> None:
    src = forward_dataset(tmp_path / "raw", [ramp(4), ramp(3, 1)], images=False)
    disc = tmp_path / "disc"
    discretize_dataset(src, disc, "dock-forward", coverage=False)
    before = tree_hashes(disc)
    out = tmp_path / "aug"
    args = ["augment", str(disc), "--out", str(out), "--mirror", "--noise", "alpha=0.02"]
    result = CliRunner().invoke(app, [*args, "--copies", "3", "--seed", "5"])
    assert result.exit_code == 0, result.output
    assert "(16 episodes, 14 augmented;" in result.output
    assert "mirror+noise: 6" in result.output
    assert tree_hashes(disc) == before
    reader = DatasetReader(out)
    eps = reader.metadata["episodes"]
    assert eps["2"]["params"] == {"sigma": {"alpha": 0.02}, "seed": 5, "copy": 0}
    mirrored = reader.episode(1).frames["observation.state"]
    original = reader.episode(0).frames["observation.state"]
    np.testing.assert_array_equal(mirrored[:, 2], -original[:, 2])


def test_augment_command_error(tmp_path: Path) -> None:
    src = forward_dataset(tmp_path / "raw", [ramp(2)], images=False)
    result = CliRunner().invoke(
        app, ["augment", str(src), "--out", str(tmp_path / "a"), "--mirror"]
    )
    assert isinstance(result.exception, NotDiscretizedError)
    assert "dataset is not discretized" in str(result.exception)
    assert not (tmp_path / "a").exists()

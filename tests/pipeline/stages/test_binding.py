"""dockrl.pipeline.stages.binding: require_discretized, the one "not discretized" error."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.errors import DatasetError, NotDiscretizedError
from dockrl.pipeline.stages.augment import augment_dataset
from dockrl.pipeline.stages.binding import require_discretized
from dockrl.pipeline.stages.coverage import coverage_report
from dockrl.pipeline.stages.discretize import discretize_dataset, load_demonstration_arrays
from dockrl.pipeline.stages.train import TrainConfig, load_training_data, train_policy
from tests.pipeline.stages.discretize_support import forward_dataset, ramp

STAGES: dict[str, Callable[[Path, Path], Any]] = {
    "train": lambda src, out: train_policy(src, out, TrainConfig(trials=1)),
    "load_training_data": lambda src, out: load_training_data(src),
    "demonstrations": lambda src, out: load_demonstration_arrays(src),
    "augment": lambda src, out: augment_dataset(src, out, mirror=True),
    "coverage": lambda src, out: coverage_report(src, out),
}


@pytest.mark.parametrize("stage", sorted(STAGES))
def test_every_stage_raises_the_one_error_for_a_raw_dataset(tmp_path: Path, stage: str) -> None:
    src = forward_dataset(tmp_path / "raw", [ramp(2)], images=False)
    with pytest.raises(NotDiscretizedError) as err:
        STAGES[stage](src, tmp_path / "out")
    assert str(err.value).startswith(f"{src}: meta/dockrl.json: spec: missing, dataset is not")
    assert isinstance(err.value, DatasetError) and not (tmp_path / "out").exists()


def test_missing_columns_and_the_stored_spec(tmp_path: Path) -> None:
    src = forward_dataset(tmp_path / "raw", [ramp(3)], images=False)
    disc = discretize_dataset(src, tmp_path / "disc", "dock-forward", coverage=False).output
    reader = DatasetReader(disc)
    bundle = require_discretized(reader)
    assert bundle.discretizer.names == ("d", "phi", "alpha")
    with pytest.raises(NotDiscretizedError, match=r"disc: nope: column missing, .* or pass a spec"):
        require_discretized(reader, ("observation.state_bins", "nope"), "or pass a spec")

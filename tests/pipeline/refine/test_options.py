"""The options of a refine run: validated once, on construction, one line naming the field."""

from __future__ import annotations

import pytest

from dockrl.errors import PipelineError
from dockrl.pipeline.refine.options import (
    RefineConfig,
    RefineOptions,
    RunSettings,
    TaskRefineOptions,
)
from dockrl.pipeline.refine.robot import RobotSettings


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: RunSettings(activation="tanh"), r"^refine: activation: 'tanh': expected one of"),
        (lambda: RunSettings(trials=0), r"^refine: trials: out of range \(0\)$"),
        (lambda: RobotSettings(trials=-1), r"^refine: trials: out of range \(-1\)$"),
        (lambda: RefineOptions(operator="robot"), r"^operator: robot: expected one of \['sim'"),
        (lambda: RefineOptions(perception="lidar"), r"^refine: perception: 'lidar': expected"),
        (lambda: RefineOptions(workers=0), r"^refine: workers: out of range \(0\)$"),
        (lambda: RefineOptions(env="gridworld"), r"env"),
        (lambda: RefineOptions(env="nope"), r"nope"),
        (lambda: TaskRefineOptions(workers=0), r"^refine: workers: out of range \(0\)$"),
        (lambda: TaskRefineOptions(operator_noise=1.5), r"^refine: operator_noise: out of range"),
        (lambda: RefineConfig(iterations=-1), r"^refine: iterations: out of range \(-1\)$"),
    ],
)
def test_a_bad_option_is_one_line_naming_the_field(make, match):
    with pytest.raises(PipelineError, match=match):
        make()


def test_a_resumed_run_takes_its_saved_settings_back():
    given = RefineOptions(env="dock-forward", trials=30, repo="lab/a", workers=2)
    saved = RefineOptions(env="dock-backward", activation="single", operator="human",
                          perception="rendered", trials=12, tag_prefix="x-")  # fmt: skip
    back = given.resumed(saved.run_params("lab/b"))
    assert back.run_params("lab/b") == saved.run_params("lab/b")
    assert back.repo == "lab/b" and back.workers == 2  # where it runs is the caller's
    assert given.resumed({}) == given

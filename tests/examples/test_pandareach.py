"""examples/pandareach end to end at a small size: panda-gym's PandaReach-v3 (pybullet).

Demonstrations of the example's operator (``dockrl teleop-sim --task``'s recorder:
MCAP and a topic map) -> discretize with the example's spec -> train single and Gaussian ->
evaluate both on the task file (Dict observation, continuous actions through the
prototypes, ``info["is_success"]``). Needs the optional extra
(``pip install -e '.[examples]'``): skipped without it, except where
``DOCKRL_REQUIRE_EXAMPLES=1`` (CI installs the extra and sets it).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dockrl.datasets.spec.discretizer import load_spec
from dockrl.errors import TaskFileError
from dockrl.evaluation.tasks.gym_task import TaskEnvFactory, load_object
from dockrl.evaluation.tasks.task_file import load_task_file, parse_task_text
from dockrl.pipeline.stages.discretize import discretize_dataset
from dockrl.pipeline.stages.evaluate import EvaluateOptions, evaluate
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations
from dockrl.pipeline.stages.train import TrainConfig, train_policy

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "pandareach"

if os.environ.get("DOCKRL_REQUIRE_EXAMPLES") != "1":
    pytest.importorskip("panda_gym", reason="the optional extra: pip install -e '.[examples]'")


def test_the_operator_reaches_every_goal() -> None:
    env = TaskEnvFactory(load_task_file(EXAMPLE / "task.toml"))()
    act = load_object("operator.py:act", str(EXAMPLE), "operator", "function")
    outcomes = []
    for seed in range(10):
        obs, info = env.reset(seed=seed)
        assert set(obs) == {"observation", "achieved_goal", "desired_goal"}  # a Dict observation
        gap = obs["desired_goal"] - obs["achieved_goal"]
        np.testing.assert_allclose(env.to_state(obs), gap, rtol=1e-6)
        while True:
            obs, _r, terminated, truncated, info = env.step(env.action_names.index(act(obs, info)))
            if terminated or truncated:
                break
        outcomes.append(info["outcome"])
    env.close()
    assert outcomes == ["success"] * 10


def test_pandareach_demos_ingest_discretize_train_evaluate(tmp_path: Path) -> None:
    # dockrl teleop-sim --task: the operator's demonstrations as MCAP, with their topic map
    report = record_demonstrations(
        EXAMPLE / "task.toml", tmp_path / "rec", TeleopOptions(n_episodes=12, seed=0)
    )
    assert report.kept >= 10
    ingest(
        [tmp_path / "rec"],
        tmp_path / "rec" / "topic_map.toml",
        tmp_path / "raw",
        IngestOptions(workers=0),
    )
    discretize_dataset(tmp_path / "raw", tmp_path / "disc", EXAMPLE / "spec.toml", coverage=False)
    results: dict[str, Any] = {}
    for activation in ("single", "gaussian"):
        pol = train_policy(
            tmp_path / "disc", tmp_path / activation, TrainConfig(activation=activation, trials=60)
        ).output
        res = evaluate(
            pol, None, EvaluateOptions(episodes=20, seed=3)
        )  # the task recorded with the demonstrations
        assert res.summary["task"] == "pandareach" and res.warnings == []
        results[activation] = res.summary
    for s in results.values():
        assert s["episodes"] == 20
        assert s["success"] + s["aborted"] == 20
        lo, hi = s["success_ci"]
        assert lo <= s["success"] / 20 <= hi
    # the Gaussian fields reach cells no demonstration visited: it succeeds more often
    assert results["gaussian"]["success"] >= results["single"]["success"]
    assert results["gaussian"]["success"] >= 10


def test_a_prototype_outside_the_action_space_is_one_line_naming_the_key() -> None:
    text = (
        (EXAMPLE / "task.toml").read_text().replace("XP = [1.0, 0.0, 0.0]", "XP = [2.0, 0.0, 0.0]")
    )
    env_def = parse_task_text(text, "task.toml", EXAMPLE)
    with pytest.raises(TaskFileError, match=r"task.toml: actions.XP: \[2.0, 0.0, 0.0\] is outside"):
        TaskEnvFactory(env_def)()
    two_d = "\n".join(
        line.rsplit(", ", 1)[0] + "]" if line[:2] in ("XP", "XN", "YP", "YN", "ZP", "ZN") else line
        for line in (EXAMPLE / "task.toml").read_text().splitlines()
    )  # every prototype 2-D for a 3-D action space
    with pytest.raises(TaskFileError, match=r"task.toml: actions.XP: shape \(2,\) does not fit"):
        TaskEnvFactory(parse_task_text(two_d, "task.toml", EXAMPLE))()


def test_the_spec_prototypes_are_the_task_actions() -> None:
    spec = load_spec(EXAMPLE / "spec.toml")
    task = load_task_file(EXAMPLE / "task.toml")
    assert spec.actions.names == task.action_names
    assert {k: tuple(v) for k, v in spec.actions.prototypes.items()} == dict(task.actions)

"""Tests of dockrl.evaluation.tasks.registry: the one task registry, and a task added in one
place running through teleop -> ingest -> discretize -> train -> evaluate."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import pytest
from mcap_ros2.reader import read_ros2_messages

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.envs import PERCEPTION_MODES, DockForwardEnv
from dockrl.evaluation.envs.docking.perceived import forward_perceived_pose
from dockrl.evaluation.envs.docking.scenario import FORWARD
from dockrl.evaluation.tasks.registry import (
    PERCEPTIONS,
    TASKS,
    Task,
    get_task,
    registered_task,
    task_for_gym_id,
    task_ids,
)


class ShortForwardEnv(DockForwardEnv):
    """A task of its own: forward docking with a shorter episode cap."""

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault("max_steps", 60)
        super().__init__(**kwargs)


FAKE = Task(
    "dock-short",
    "dockrl-test/DockShort-v0",
    ShortForwardEnv,
    ("d", "phi", "alpha"),
    ("cm", "cm", "rad"),
    "dock-forward",
    scenario=FORWARD,
    state_type="test_msgs/msg/ShortDockState",
    task_text="dock short",
    allow_nan=True,
    perceived_pose=forward_perceived_pose,
)


def test_builtin_tasks_and_lookups() -> None:
    assert task_ids() == ["dock-backward", "dock-forward", "gridworld"]
    assert task_ids(docking=True) == ["dock-backward", "dock-forward"]
    assert get_task("dockrl/GridWorld-v0").start_option == "start_pose"
    assert get_task("dock-backward").state_units == ("cm", "cm", "rad")
    assert task_for_gym_id("nope/X-v0") is None
    for t in TASKS.values():
        assert t.gym_id in gym.registry
        env = gym.make(t.gym_id)
        try:
            assert env.observation_space.shape == (len(t.state_names),)
            if t.docking:
                assert tuple(env.unwrapped.state_names) == t.state_names
        finally:
            env.close()
    assert [len(get_task(i).landmarks) for i in ("dock-forward", "gridworld")] == [2, 0]
    assert set(PERCEPTIONS) == set(PERCEPTION_MODES)


def test_unknown_and_invalid_tasks_name_the_parameter() -> None:
    with pytest.raises(EvaluationError, match=r"^env: unknown docking task 'gridworld'"):
        get_task("gridworld", docking=True)
    with pytest.raises(EvaluationError, match=r"^task x: state_units: one per state name"):
        Task("x", "x/X-v0", "m:C", ("a",), (), "p")
    with pytest.raises(EvaluationError, match=r"task x: state_type: a docking task"):
        Task("x", "x/X-v0", "m:C", ("a",), ("m",), "p", scenario=FORWARD)
    with (
        pytest.raises(EvaluationError, match=r"'dock-forward' is already registered"),
        registered_task(get_task("dock-forward")),
    ):
        pass  # pragma: no cover
    assert "dock-forward" in TASKS


@pytest.mark.slow
def test_a_task_registered_in_one_place_runs_every_stage(tmp_path: Path) -> None:
    from dockrl.commands import choices
    from dockrl.datasets.lerobot.reader import DatasetReader
    from dockrl.datasets.recordings.topic_map import load_topic_map
    from dockrl.pipeline.stages.discretize import discretize_dataset
    from dockrl.pipeline.stages.evaluate import EvaluateOptions, evaluate
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest
    from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations
    from dockrl.pipeline.stages.train import TrainConfig, train_policy

    with registered_task(FAKE):
        assert "dock-short" in choices.docking_tasks()
        rep = record_demonstrations(
            "dock-short", tmp_path / "rec", TeleopOptions(n_episodes=3, seed=2)
        )
        assert rep.kept >= 1
        schemas = {m.schema.name for m in read_ros2_messages(str(rep.files[0]))}
        assert "test_msgs/msg/ShortDockState" in schemas
        raw = ingest(
            rep.files, load_topic_map(rep.topic_map), tmp_path / "raw", IngestOptions(workers=0)
        )
        reader = DatasetReader(raw.output)
        assert reader.episode(0).task == "dock short"
        disc = discretize_dataset(raw.output, tmp_path / "disc", FAKE.preset, coverage=False)
        train_policy(disc.output, tmp_path / "policy", TrainConfig(trials=20))
        out = evaluate(
            tmp_path / "policy",
            "dock-short",
            EvaluateOptions(
                episodes=3,
                seed=0,
                out_dir=tmp_path / "eval",
                plot_episodes=[0],
                perception="analytic",
            ),
        )
        assert out.summary["env"] == "dockrl-test/DockShort-v0"
        assert out.summary["perception"] == "analytic"  # a docking task
        assert max(e.steps for e in out.result.episodes) <= 60  # the task's own env
        line = (tmp_path / "eval" / "trajectories.jsonl").read_text().splitlines()[0]
        poses = json.loads(line)["perceived_poses"]
        assert len(poses) == out.result.episodes[0].steps + 1  # reconstructed, one per state
        assert (tmp_path / "eval" / "fig8_episode_0.png").read_bytes()[:4] == b"\x89PNG"
    assert "dock-short" not in TASKS and "dockrl-test/DockShort-v0" not in gym.registry
    with pytest.raises(EvaluationError, match=r"unknown task 'dock-short'"):
        get_task("dock-short")

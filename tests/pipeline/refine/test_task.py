"""``refine --task``: the loop on a task defined only by a task file (MountainCar
through a TOML file and an operator in tmp_path, no dockrl change):
teleop -> ingest -> discretize -> train -> evaluate -> refine, take-over and random."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.errors import PipelineError, TaskFileError
from dockrl.pipeline.refine.loop import RefineConfig
from dockrl.pipeline.refine.options import TaskRefineOptions
from dockrl.pipeline.refine.task import run_task_refine
from dockrl.pipeline.stages.discretize import discretize_dataset
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations

TASK = """
name = "tiny-car"
[env]
id = "MountainCar-v0"
max_episode_steps = 200
[state]
position = "observation[0]"
velocity = "observation[1]"
[actions]
LEFT = 0
NONE = 1
RIGHT = 2
[outcome]
success = "terminated"
[outcome.aborts]
truncated = "time_limit"
[operator]
function = "drive.py:act"
"""

OPERATOR = """
def act(observation, info):
    return "RIGHT" if float(observation[1]) >= 0.0 else "LEFT"
"""

SPEC = """
name = "tiny-car"
[[variables]]
name = "position"
feature = "observation.state"
component = "position"
range = [-1.2, 0.6]
bins = 18
out_of_range = "clip"
[[variables]]
name = "velocity"
feature = "observation.state"
component = "velocity"
range = [-0.07, 0.07]
bins = 14
out_of_range = "clip"
[actions]
feature = "action"
names = ["LEFT", "NONE", "RIGHT"]
"""

#: a MountainCar whose reset ignores the seed on replays: not deterministic
SHAKY = """
import gymnasium
from gymnasium.envs.classic_control.mountain_car import MountainCarEnv

class Shaky(MountainCarEnv):
    calls = 0
    def reset(self, *, seed=None, options=None):
        Shaky.calls += 1
        return super().reset(seed=None if seed is None else seed + Shaky.calls, options=options)
"""


def _base(tmp_path: Path, task_text: str = TASK) -> tuple[Path, Path]:
    (tmp_path / "drive.py").write_text(OPERATOR)
    (tmp_path / "shaky.py").write_text(SHAKY)
    task = tmp_path / "task.toml"
    task.write_text(task_text)
    (tmp_path / "spec.toml").write_text(SPEC)
    rec = tmp_path / "rec"
    record_demonstrations(task, rec, TeleopOptions(n_episodes=2, seed=0, until_kept=True))
    ingest([rec], rec / "topic_map.toml", tmp_path / "ds", IngestOptions(workers=0))
    discretize_dataset(tmp_path / "ds", tmp_path / "dsd", tmp_path / "spec.toml", coverage=False)
    return task, tmp_path / "dsd"


def test_refine_on_a_task_file_grows_the_dataset(tmp_path: Path) -> None:
    _task, base = _base(tmp_path)
    n_base = DatasetReader(base).info.total_episodes
    cfg = RefineConfig(iterations=1, demos_per_iteration=2, eval_episodes=4, seed=0,
                       stop_at_target=False)  # fmt: skip
    # no --task: the dataset's recorded task
    opts = TaskRefineOptions(activation="single", trials=30)
    result, paths = run_task_refine(base, tmp_path / "out", cfg, opts, hub=tmp_path / "hub")
    assert result.status == "done" and paths.markdown.is_file()
    assert set(result.arms) == {"takeover", "random"}
    ev = result.outcomes("takeover", 0)
    failed_seeds = {int(ev.poses[i][0]) for i in ev.failed()}
    reqs = result.requests("takeover", 0)
    assert reqs and {int(r.pose[0]) for r in reqs} <= failed_seeds
    for r in reqs:  # the replayed prefix is the evaluation's up to the take-over step
        assert len(r.provenance["prefix_actions"]) == r.provenance["step"] == int(r.pose[1])
    for arm in ("takeover", "random"):
        last = result.arm_rows(arm)[-1]
        grown = DatasetReader(result.path(last["dataset"])).info.total_episodes
        assert grown == n_base + last["demos_added"] and last["demos_added"] >= 1
    random_seeds = {int(r.pose[0]) for r in result.requests("random", 0)}
    assert random_seeds.isdisjoint(failed_seeds)


def test_takeover_on_a_nondeterministic_env_is_one_error(tmp_path: Path) -> None:
    shaky = TASK.replace('id = "MountainCar-v0"', 'entry_point = "shaky.py:Shaky"')
    _task, base = _base(tmp_path, shaky)
    cfg = RefineConfig(iterations=1, demos_per_iteration=1, eval_episodes=3, seed=0,
                       arms=("takeover",), stop_at_target=False)  # fmt: skip
    opts = TaskRefineOptions(task=tmp_path / "task.toml", trials=30, activation="single")
    with pytest.raises(TaskFileError, match=r"not deterministic under replay.*--arms random"):
        run_task_refine(base, tmp_path / "out", cfg, opts, hub=tmp_path / "hub")
    cfg = RefineConfig(iterations=1, demos_per_iteration=1, eval_episodes=3, seed=0,
                       arms=("random",), stop_at_target=False)  # fmt: skip
    result, _ = run_task_refine(base, tmp_path / "out2", cfg, opts, hub=tmp_path / "hub")
    assert result.arm_rows("random")[-1]["demos_added"] == 1


def _cli(base: Path, tmp_path: Path, capsys: Any, *extra: str) -> str:
    """``dockrl refine`` through the console entry point: its one stderr line (exit 1)."""
    from dockrl.cli import main

    args = ["refine", str(base), "--out", str(tmp_path / "cli-out"), "--hub",
            str(tmp_path / "hub"), "--iterations", "1", "--eval-episodes", "3",
            "--demos-per-iteration", "1", "--activation", "single", "--trials", "30",
            "--run-budget", *extra]  # fmt: skip
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 1
    lines = str(capsys.readouterr().err).splitlines()  # progress lines, then the error
    errors = [ln for ln in lines if ln.startswith("dockrl: error: ")]
    assert len(errors) == 1 and lines[-1] == errors[0]
    return errors[0]


def test_cli_refine_task_errors_are_one_line(tmp_path: Path, capsys: Any) -> None:
    shaky = TASK.replace('id = "MountainCar-v0"', 'entry_point = "shaky.py:Shaky"')
    task, base = _base(tmp_path, shaky)
    err = _cli(base, tmp_path, capsys, "--task", str(task), "--arms", "takeover")
    assert re.search(r"task.toml: env .* not deterministic under replay.*--arms random", err)
    err = _cli(base, tmp_path, capsys, "--task", str(task), "--env", "dock-forward")
    assert "--env dock-forward: give one of them" in err
    err = _cli(base, tmp_path, capsys, "--task", str(task), "--operator", "human")
    assert "no --add / --operator human" in err


def test_takeover_replays_the_prefix_and_records_the_continuation(tmp_path: Path) -> None:
    import numpy as np

    from dockrl.evaluation.tasks.gym_task import TaskEnv
    from dockrl.evaluation.tasks.registry import resolve_task
    from dockrl.pipeline.refine.loop import Request
    from dockrl.pipeline.refine.task import TaskStages
    from dockrl.pipeline.stages.teleop_task import operator_of

    task, base = _base(tmp_path)
    ts = TaskStages(resolve_task(task), activation="gaussian", trials=30, operator_noise=0.0)
    policy = ts.train(base, tmp_path / "policy", 0)
    ev = ts.evaluate(policy, 3, 5, None)
    i, path = next((i, p) for i, p in ev.paths.items() if p.steps > 60)
    t, seed = 50, int(ev.poses[i][0])
    prov = {
        "strategy": "takeover",
        "step": t,
        "prefix_actions": list(path.actions[:t]),
        "prefix_states": path.perceived[: t + 1].tolist(),
    }
    req = Request((float(seed), float(t)), (float(seed),), prov)
    env = TaskEnv(ts.definition)
    ep = ts._demonstrate(env, operator_of(ts.definition), req, np.random.default_rng(0), "r")
    env.close()
    # the continuation starts at the evaluation's state of step t, within the time limit left
    assert ep.states[0] == pytest.approx(path.perceived[t].tolist())
    assert 1 <= len(ep.actions) <= 200 - t
    bad = {**prov, "prefix_states": (path.perceived[: t + 1] + 0.01).tolist()}
    env = TaskEnv(ts.definition)
    with pytest.raises(TaskFileError, match=r"after reset\(seed=\d+\) and 0 recorded actions"):
        ts._demonstrate(env, None, Request(req.pose, req.start, bad), None, "r")
    env.close()


def test_task_of_warns_when_the_given_task_is_not_the_recorded_one(tmp_path: Path) -> None:
    from dockrl.pipeline.refine.task import task_of

    task, base = _base(tmp_path)
    found, warning = task_of(base, None, tmp_path / "hub")
    assert found.definition is not None and found.definition.name == "tiny-car"
    assert task_of(base, task, tmp_path / "hub")[1] is None
    other = tmp_path / "other.toml"
    other.write_text(TASK.replace("max_episode_steps = 200", "max_episode_steps = 150"))
    found, warning = task_of(base, other, tmp_path / "hub")
    assert found.definition is not None and found.definition.max_episode_steps == 150
    assert warning is not None and re.search(
        r"differs from the task 'tiny-car'.*meta/dockrl.json", warning
    )
    with pytest.raises(PipelineError, match=r"'dock-forward' is a built-in docking task"):
        task_of(base, "dock-forward", tmp_path / "hub")

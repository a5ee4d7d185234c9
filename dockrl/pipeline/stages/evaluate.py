"""Stage ``evaluate``: a policy in simulation -> summary JSON, trajectories, Fig. 8 plots.

Outputs (``out_dir``): ``summary.json`` (the keys of
:meth:`~dockrl.evaluation.rollouts.EvaluationResult.summary` plus the run's
parameters), ``trajectories.jsonl`` (one episode per line: true and
perceived states / poses, actions) and ``fig8_episode_<i>.png`` for the
chosen episodes (perceived vs true path, the paper's Fig. 8).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dockrl.errors import EvaluationError, PipelineError
from dockrl.evaluation.rollouts import (
    EpisodeRecord,
    EvaluationResult,
    evaluate_policy,
)
from dockrl.evaluation.tasks.registry import PERCEPTIONS, Task, get_task, task_for_gym_id
from dockrl.executors import Executor, using_executor
from dockrl.io.outputs import refuse_existing
from dockrl.progress import Progress

SUMMARY = "summary.json"
TRAJECTORIES = "trajectories.jsonl"


def load_start_list(path: str | Path) -> list[list[float]]:
    """Start poses for evaluation: a JSON list of number lists (docking ``[x, y, yaw]``,
    grid world ``[x, y]``); the env validates each pose."""
    source = Path(path)
    try:
        data = json.loads(source.read_text(encoding="utf-8"))
    except OSError as err:
        msg = f"{source}: cannot read start poses: {err.strerror}"
        raise PipelineError(msg) from err
    except json.JSONDecodeError as err:
        msg = f"{source}: not JSON: {err.msg} (line {err.lineno})"
        raise PipelineError(msg) from err
    ok = isinstance(data, list) and data and all(isinstance(p, list) and p for p in data)
    if not ok or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for p in data for v in p
    ):
        msg = f"{source}: starts: expected a non-empty JSON list of number lists"
        raise PipelineError(msg)
    return [[float(v) for v in p] for p in data]


def env_kwargs(env: str, perception: str) -> dict[str, Any]:
    """gymnasium.make keyword arguments of ``env`` for a perception mode."""
    if perception not in PERCEPTIONS:
        msg = f"perception: unknown mode {perception!r} (known: {', '.join(PERCEPTIONS)})"
        raise PipelineError(msg)
    if _task(env).docking:
        return {"perception": perception}
    if perception != "analytic":
        msg = f"perception: {env} has no camera; only docking envs take {perception!r}"
        raise PipelineError(msg)
    return {}


@dataclass
class EvaluateOutput:
    """What :func:`evaluate` produced."""

    result: EvaluationResult
    summary: dict[str, Any]
    output: Path | None = None  # ``out_dir``, None without one
    json_path: Path | None = None
    plots: list[Path] = field(default_factory=list)

    @property
    def trajectories(self) -> Path | None:
        return self.output / TRAJECTORIES if self.output is not None else None


def _task(env: str) -> Task:
    try:
        return get_task(env, field="env")
    except EvaluationError as err:
        raise PipelineError(str(err)) from err


def add_perceived_poses(record: EpisodeRecord, env_id: str) -> None:
    """Fill ``record.perceived_poses`` (docking: reconstructed; grid world: the true cells)."""
    task = task_for_gym_id(env_id)
    to_pose = task.perceived_pose if task is not None else None
    if to_pose is None:
        record.perceived_poses = [list(p) for p in record.true_poses]
    else:
        record.perceived_poses = [to_pose(s) for s in record.perceived]


def plot_episode(record: EpisodeRecord, env_id: str, path: Path, *, title: str = "") -> Path:
    """Fig. 8 of one evaluated episode (perceived poses reconstructed from the states)."""
    from dockrl.evaluation.plots.trajectory import save_trajectory_plot, trajectory_figure

    task = task_for_gym_id(env_id)
    grid = task is None or task.perceived_pose is None
    if not record.perceived_poses:
        add_perceived_poses(record, env_id)
    perceived = None if grid else record.perceived_poses
    fig = trajectory_figure(
        record.true_poses,
        perceived,
        record.actions,
        title=title,
        landmarks=task.landmarks if task is not None else [],
        grid=grid,
    )
    return save_trajectory_plot(fig, path)


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


def write_json(path: Path, data: dict[str, Any]) -> Path:
    """Write ``data`` as JSON (NaN as null); errors name the file."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(_jsonable(data), indent=2) + "\n", encoding="utf-8")
    except OSError as err:
        msg = f"{path}: cannot write JSON: {err.strerror}"
        raise PipelineError(msg) from err
    return path


def load_policy(policy_dir: str | Path) -> Any:
    """``Policy.load`` (imported lazily; training is not needed to list commands)."""
    from dockrl.training.policy import Policy

    return Policy.load(policy_dir)


def _run(
    pol: Any,
    env: str,
    n_episodes: int,
    seed: int | None,
    workers: int,
    starts: Sequence[Sequence[float]] | None,
    out_dir: str | Path | None,
    max_steps: int | None,
    kwargs: dict[str, Any],
    progress: Progress | None,
    selection: str,
    ex: Executor,
) -> Any:
    return evaluate_policy(
        pol,
        env,
        n_episodes,
        seed=seed,
        workers=workers,
        starts=starts,
        record_trajectories=out_dir is not None,
        max_steps=max_steps,
        env_kwargs=kwargs,
        progress=progress,
        selection=selection,
        executor=ex,
    )


def evaluate(
    policy: str | Path | Any,
    env: str,
    n_episodes: int,
    *,
    seed: int | None = 0,
    workers: int = 1,
    perception: str = "analytic",
    plot_episodes: Sequence[int] = (),
    out_dir: str | Path | None = None,
    json_path: str | Path | None = None,
    selection: str = "greedy-random",
    greedy: bool | None = None,
    starts: Sequence[Sequence[float]] | None = None,
    max_steps: int | None = None,
    progress: Progress | None = None,
    executor: str | Executor = "local",
    address: str | None = None,
    overwrite: bool = False,
) -> EvaluateOutput:
    """Evaluate a policy (a directory or a loaded policy) on ``env`` and write the outputs.

    ``executor`` (a name or an :class:`~dockrl.executors.Executor`, which is
    left open): ``"ray"`` runs the episodes as Ray tasks (``address`` of an
    existing cluster, or a local instance); the results are identical to the
    local pool's.

    ``plot_episodes`` needs ``out_dir``; indices must be < ``n_episodes``.
    ``selection``: see :func:`dockrl.evaluation.rollouts.select_action`;
    ``greedy=True`` is a shorthand for ``selection="greedy"`` (``False`` keeps
    ``selection``). A non-empty ``out_dir`` or an existing ``json_path`` is
    refused before any episode runs unless ``overwrite``.
    """
    if greedy:
        selection = "greedy"
    task = _task(env)
    kwargs = env_kwargs(env, perception)
    bad = [i for i in plot_episodes if not 0 <= i < n_episodes]
    if bad:
        msg = f"plot_episodes: {bad} outside the {n_episodes} evaluated episodes"
        raise PipelineError(msg)
    if plot_episodes and out_dir is None:
        msg = "plot_episodes: needs out_dir for the PNG files"
        raise PipelineError(msg)
    policy_inputs = [policy] if isinstance(policy, str | Path) else []
    for target in (out_dir, json_path):
        if target is not None:
            refuse_existing(target, overwrite, inputs=policy_inputs)
    pol = load_policy(policy) if isinstance(policy, str | Path) else policy
    with using_executor(executor, workers=workers, address=address) as ex:
        result = _run(
            pol,
            env,
            n_episodes,
            seed,
            workers,
            starts,
            out_dir,
            max_steps,
            kwargs,
            progress,
            selection,
            ex,
        )
    summary = result.summary()
    summary.update(
        policy=str(policy) if isinstance(policy, str | Path) else type(policy).__name__,
        seed=seed,
        perception=perception if task.docking else None,
        action_selection=selection,
    )
    output = EvaluateOutput(result, summary)
    if out_dir is not None:
        out = Path(out_dir)
        output.output = out
        write_json(out / SUMMARY, summary)
        for rec in result.episodes:
            add_perceived_poses(rec, result.env_id)
        result.save_trajectories(out / TRAJECTORIES)
        for i in plot_episodes:
            rec = result.episodes[i]
            title = (
                f"{env} episode {i}: {rec.outcome}, {rec.steps} steps (red true, blue perceived)"
            )
            output.plots.append(
                plot_episode(rec, result.env_id, out / f"fig8_episode_{i}.png", title=title)
            )
    if json_path is not None:
        output.json_path = write_json(Path(json_path), summary)
    return output

"""Stage ``evaluate``: a policy in simulation -> summary JSON, trajectories, Fig. 8 plots.

Outputs (``out_dir``): ``summary.json`` (the keys of
:meth:`~dockrl.evaluation.rollouts.EvaluationResult.summary` plus the run's
parameters), ``trajectories.jsonl`` (one episode per line: true and
perceived states / poses, actions) and ``fig8_episode_<i>.png`` for the
chosen episodes (perceived vs true path, the paper's Fig. 8).
"""

from __future__ import annotations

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
from dockrl.evaluation.tasks.registry import (
    PERCEPTIONS,
    Task,
    recorded_task,
    resolve_task,
    task_for_gym_id,
    task_mismatch,
)
from dockrl.executors import EXECUTORS, Executor, using_executor
from dockrl.io.jsonio import read_json, write_json
from dockrl.io.outputs import refuse_existing
from dockrl.progress import Progress
from dockrl.training.selection import SELECTIONS

SUMMARY = "summary.json"
TRAJECTORIES = "trajectories.jsonl"


def load_start_list(path: str | Path) -> list[list[float]]:
    """Start poses for evaluation: a JSON list of number lists (docking ``[x, y, yaw]``,
    grid world ``[x, y]``); the env validates each pose."""
    source = Path(path)
    data = read_json(source, PipelineError, "start-pose file")
    ok = isinstance(data, list) and data and all(isinstance(p, list) and p for p in data)
    if not ok or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for p in data for v in p
    ):
        msg = f"{source}: starts: expected a non-empty JSON list of number lists"
        raise PipelineError(msg)
    return [[float(v) for v in p] for p in data]


def env_kwargs(env: str | Task, perception: str) -> dict[str, Any]:
    """gymnasium.make keyword arguments of ``env`` for a perception mode (one of
    :data:`PERCEPTIONS`, as :class:`EvaluateOptions` checks); a camera-less env takes
    only ``analytic``."""
    task = _task(env)
    env = task.id
    if task.docking:
        return {"perception": perception}
    if perception != "analytic":
        msg = f"perception: {env} has no camera; only docking envs take {perception!r}"
        raise PipelineError(msg)
    return {}


@dataclass(frozen=True)
class EvaluateOptions:
    """How :func:`evaluate` runs, checked once when built (one-line
    :class:`~dockrl.errors.PipelineError` naming the field).

    ``episodes``: test trials (>= 0); ``workers`` >= 1; ``perception``: one of
    :data:`~dockrl.evaluation.tasks.registry.PERCEPTIONS` (an env without a
    camera takes only ``analytic``, checked by :func:`evaluate`);
    ``plot_episodes``: episode indices (< ``episodes``) drawn as Fig. 8 PNGs
    into ``out_dir``, which they need; ``selection``: see
    :func:`dockrl.evaluation.rollouts.select_action`, ``greedy=True`` a
    shorthand for ``selection="greedy"`` (``False`` / None keep
    ``selection``); ``starts``: start poses, cycled; ``max_steps`` >= 1 or
    None (the env's limit); ``executor`` (a name or an
    :class:`~dockrl.executors.Executor`, which is left open): ``"ray"`` runs
    the episodes as Ray tasks (``address`` of an existing cluster, or a local
    instance), with the local pool's results; ``overwrite``: replace an
    existing ``out_dir`` / ``json_path``.

    >>> EvaluateOptions(episodes=4, greedy=True).selection
    'greedy'
    >>> EvaluateOptions(episodes=2, plot_episodes=[5], out_dir="ev")
    Traceback (most recent call last):
    ...
    dockrl.errors.PipelineError: plot_episodes: [5] outside the 2 evaluated episodes
    """

    episodes: int
    seed: int | None = 0
    workers: int = 1
    perception: str = "analytic"
    plot_episodes: Sequence[int] = ()
    out_dir: str | Path | None = None
    json_path: str | Path | None = None
    selection: str = "greedy-random"
    greedy: bool | None = None
    starts: Sequence[Sequence[float]] | None = None
    max_steps: int | None = None
    executor: str | Executor = "local"
    address: str | None = None
    overwrite: bool = False

    def __post_init__(self) -> None:
        if self.greedy:
            object.__setattr__(self, "selection", "greedy")
        _check_count("episodes", self.episodes, 0)
        _check_count("workers", self.workers, 1)
        if self.max_steps is not None:
            _check_count("max_steps", self.max_steps, 1)
        if self.perception not in PERCEPTIONS:
            msg = f"perception: unknown mode {self.perception!r} (known: {', '.join(PERCEPTIONS)})"
            raise PipelineError(msg)
        if self.selection not in SELECTIONS:
            msg = f"selection: expected one of {list(SELECTIONS)}, got {self.selection!r}"
            raise PipelineError(msg)
        if isinstance(self.executor, str) and self.executor not in EXECUTORS:
            known = ", ".join(sorted(EXECUTORS))
            msg = f"executor: unknown executor {self.executor!r} (choose from {known})"
            raise PipelineError(msg)
        bad = [i for i in self.plot_episodes if not 0 <= i < self.episodes]
        if bad:
            msg = f"plot_episodes: {bad} outside the {self.episodes} evaluated episodes"
            raise PipelineError(msg)
        if self.plot_episodes and self.out_dir is None:
            msg = "plot_episodes: needs out_dir for the PNG files"
            raise PipelineError(msg)


def _check_count(name: str, value: Any, least: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        msg = f"{name}: expected an integer >= {least}, got {value!r}"
        raise PipelineError(msg)


@dataclass
class EvaluateOutput:
    """What :func:`evaluate` produced."""

    result: EvaluationResult
    summary: dict[str, Any]
    output: Path | None = None  # ``out_dir``, None without one
    json_path: Path | None = None
    plots: list[Path] = field(default_factory=list)
    #: e.g. the given task differs from the one the policy was trained for
    warnings: list[str] = field(default_factory=list)

    @property
    def trajectories(self) -> Path | None:
        return self.output / TRAJECTORIES if self.output is not None else None


def _task(env: str | Path | Task) -> Task:
    if isinstance(env, Task):
        return env
    try:
        return resolve_task(env, field="env")
    except EvaluationError as err:
        raise PipelineError(str(err)) from err


def policy_task(pol: Any, given: str | Path | Task | None, where: str) -> tuple[Task, list[str]]:
    """The task to evaluate ``pol`` on: ``given``, else the one its training data came
    from (``source.task``); a given task that differs from the recorded one is a warning
    naming both. A task file's state names and labels must be the policy's."""
    recorded = (getattr(pol, "source", None) or {}).get("task")
    if given is None:
        if recorded is None:
            msg = f"{where}: task: the policy records no task; pass --task FILE or --env ID"
            raise PipelineError(msg)
        task = recorded_task(recorded, where)
        warnings: list[str] = []
    else:
        task = _task(given)
        warning = task_mismatch(task, recorded, where)
        warnings = [warning] if warning else []
    check_policy_fits(pol, task, where)
    return task, warnings


def check_policy_fits(pol: Any, task: Task, where: str) -> None:
    """A task file's state components must be the policy's variables (in order) and
    every policy action one of the task's labels."""
    d = task.definition
    spec = getattr(pol, "discretizer_spec", None)
    if d is None or not isinstance(spec, dict):
        return
    comps = [str(v.get("component", v.get("name"))) for v in spec.get("variables", [])]
    if comps != list(d.state_names):
        msg = (
            f"{d.source}: state: components {list(d.state_names)} are not the variables"
            f" {comps} of the policy {where} (same names, same order)"
        )
        raise PipelineError(msg)
    unknown = [a for a in getattr(pol, "action_names", []) if a not in d.actions]
    if unknown:
        msg = f"{d.source}: actions: the policy {where} has labels {unknown} the task lacks"
        raise PipelineError(msg)


def add_perceived_poses(record: EpisodeRecord, env_id: str) -> None:
    """Fill ``record.perceived_poses`` (docking: reconstructed; grid world: the true cells)."""
    task = task_for_gym_id(env_id)
    to_pose = task.perceived_pose if task is not None else None
    if to_pose is None:
        record.perceived_poses = [list(p) for p in record.true_poses]
    else:
        record.perceived_poses = [to_pose(s) for s in record.perceived]


def plot_episode(
    record: EpisodeRecord,
    env_id: str,
    path: Path,
    *,
    title: str = "",
    task: Task | None = None,
) -> Path:
    """Fig. 8 of one evaluated episode (perceived poses reconstructed from the states);
    a task file's episode is drawn as its state-space path."""
    from dockrl.evaluation.plots.trajectory import save_trajectory_plot, trajectory_figure

    if task is not None and task.definition is not None:
        from dockrl.evaluation.plots.state_path import state_path_figure

        fig = state_path_figure(record.perceived, task.state_names, title=title)
        return save_trajectory_plot(fig, path)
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


def write_summary(path: Path, data: dict[str, Any]) -> Path:
    """Write ``data`` as JSON (NaN as null) atomically; errors name the file."""
    try:
        write_json(path, _jsonable(data))
    except OSError as err:
        msg = f"{path}: cannot write JSON: {err.strerror}"
        raise PipelineError(msg) from err
    return path


def load_policy(policy_dir: str | Path) -> Any:
    """``Policy.load`` (imported lazily; training is not needed to list commands)."""
    from dockrl.training.policy import Policy

    return Policy.load(policy_dir)


def _write_outputs(
    output: EvaluateOutput, out: Path, task: Task, plot_episodes: Sequence[int]
) -> None:
    """summary.json, trajectories.jsonl and the plots of ``plot_episodes`` into ``out``."""
    result = output.result
    output.output = out
    write_summary(out / SUMMARY, output.summary)
    for rec in result.episodes:
        add_perceived_poses(rec, result.env_id)
    result.save_trajectories(out / TRAJECTORIES)
    for i in plot_episodes:
        rec = result.episodes[i]
        what = "state path" if task.definition else "red true, blue perceived"
        title = f"{task.id} episode {i}: {rec.outcome}, {rec.steps} steps ({what})"
        png = out / f"fig8_episode_{i}.png"
        output.plots.append(plot_episode(rec, result.env_id, png, title=title, task=task))


def evaluate(
    policy: str | Path | Any,
    env: str | Path | Task | None,
    options: EvaluateOptions,
    *,
    progress: Progress | None = None,
) -> EvaluateOutput:
    """Evaluate a policy (a directory or a loaded policy) on ``env`` and write the outputs.

    ``env``: a task id, a task file's path or a :class:`Task`; None takes the
    task the policy's data came from (``source.task``). A task file's episodes
    run in envs each worker builds from the file
    (:class:`~dockrl.evaluation.tasks.gym_task.TaskEnvFactory`). ``options``:
    see :class:`EvaluateOptions` (checked when built; here only what needs the
    task: ``perception`` of an env without a camera). A non-empty ``out_dir`` or
    an existing ``json_path`` is refused before any episode runs unless
    ``overwrite``.
    """
    opt = options
    given = _task(env) if env is not None else None
    if given is not None:
        env_kwargs(given, opt.perception)  # a wrong perception fails before anything runs
    from_dir = isinstance(policy, str | Path)
    for target in (opt.out_dir, opt.json_path):
        if target is not None:
            refuse_existing(target, opt.overwrite, inputs=[policy] if from_dir else [])
    pol = load_policy(policy) if from_dir else policy
    task, warnings = policy_task(pol, given, str(policy) if from_dir else "")
    result = _run(pol, task, opt, progress)
    summary = result.summary()
    summary.update(
        policy=str(policy) if from_dir else type(policy).__name__,
        seed=opt.seed, perception=opt.perception if task.docking else None,
        action_selection=opt.selection, task=task.id, warnings=warnings,
    )  # fmt: skip
    output = EvaluateOutput(result, summary, warnings=warnings)
    if opt.out_dir is not None:
        _write_outputs(output, Path(opt.out_dir), task, opt.plot_episodes)
    if opt.json_path is not None:
        output.json_path = write_summary(Path(opt.json_path), summary)
    return output


def _run(pol: Any, task: Task, opt: EvaluateOptions, progress: Progress | None) -> Any:
    """The episodes of ``opt`` on ``task`` (a task file's env by its entry point)."""
    kwargs = env_kwargs(task, opt.perception)
    run_env: Any = task.entry_point if task.definition is not None else task.id
    with using_executor(opt.executor, workers=opt.workers, address=opt.address) as ex:
        return evaluate_policy(
            pol,
            run_env,
            opt.episodes,
            seed=opt.seed,
            workers=opt.workers,
            starts=opt.starts,
            record_trajectories=opt.out_dir is not None,
            max_steps=opt.max_steps,
            env_kwargs=kwargs,
            progress=progress,
            selection=opt.selection,
            executor=ex,
        )

"""Stage ``teleop-sim``: simulated tele-operated demonstrations, recorded as MCAP.

The simulated operator (:class:`~dockrl.evaluation.envs.docking.teleop.ExpertOperator`)
drives a docking env; every episode becomes one ROS 2 MCAP file
(:mod:`dockrl.evaluation.envs.docking.recorder`) with the topics a real robot
logs, and ``topic_map.toml`` beside them tells ``dockrl ingest`` how to read
them (docs/topic-map.md). Only successful demonstrations are kept unless
``keep_failed``; the report (``teleop_report.json``) says how many were
discarded and why.

Attempt *i* uses the seed ``SeedSequence(seed).spawn(n)[i]`` and the file
``episode_{i:04d}.mcap`` (numbered by attempt, so a discarded attempt
leaves a gap, never a renumbering).

>>> print(topic_map_toml("dock-forward", images=False).splitlines()[0])
fps = 2
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from dockrl.errors import EvaluationError, PipelineError
from dockrl.evaluation.envs.docking.recorder import EpisodeRecorder, Topics
from dockrl.evaluation.envs.docking.robot import ACTIONS, NOMINAL, Pose
from dockrl.evaluation.envs.docking.teleop import (
    ExpertOperator,
    OperatorNoise,
    TeleopEpisode,
    never_goal,
    teleoperate,
)
from dockrl.evaluation.tasks.registry import Task, get_task, resolve_task
from dockrl.pipeline.stages.teleop_common import (
    REPORT,
    STEP_PERIOD_S,
    TeleopOptions,
    TeleopReport,
    attempt_seed,
    prepare_output,
    topic_map_head,
)
from dockrl.progress import Progress, Tally

__all__ = [
    "TeleopOptions",
    "TeleopReport",
    "load_starts",
    "record_demonstrations",
    "topic_map_toml",
]


def _task(env: str) -> Task:
    try:
        return get_task(env, docking=True, field="env")
    except EvaluationError as err:
        raise PipelineError(str(err)) from err


def topic_map_toml(env: str, *, images: bool, topics: Topics | None = None) -> str:
    """The ingest topic map (docs/topic-map.md) for recordings of ``env``."""
    task = _task(env)
    t = topics or Topics()
    q = json.dumps
    lines = topic_map_head("nao-sim", task.task_text, t.action, t.state, task.state_names)
    if task.allow_nan:
        lines.append("allow_nan = true  # NaN = marker not detected")
    lines += [
        "",
        "[action]",
        f"topic = {q(t.action)}",
        'field = "data"',
        "names = [" + ", ".join(q(a) for a in ACTIONS) + "]",
        "# the step each label commands: forward (m), lateral (m, left +), turn (rad, left +)",
        'command_names = ["forward", "lateral", "turn"]',
        "commands = { "
        + ", ".join(f"{a} = [{', '.join(repr(float(v)) for v in NOMINAL[a])}]" for a in ACTIONS)
        + " }",
    ]
    if images:
        lines += ["", "[cameras.head]", f"topic = {q(t.image)}", "max_age = 0.1"]
    lines += ["", "[success]", f"topic = {q(t.docked)}", 'field = "data"', ""]
    return "\n".join(lines)


def load_starts(path: str | Path) -> list[Pose]:
    """Start poses from a JSON file: a list of ``[x, y, yaw]`` (m, m, rad)."""
    from dockrl.evaluation.envs.docking.envs import parse_pose
    from dockrl.pipeline.stages.evaluate import load_start_list

    poses = []
    for i, item in enumerate(load_start_list(path)):
        try:
            poses.append(parse_pose(item, field=f"starts[{i}]"))
        except EvaluationError as err:
            msg = f"{path}: {err}"
            raise PipelineError(msg) from err
    return poses


def _make_env(
    env: str, perception: str, end_on: str, geometry: Mapping[str, float] | None = None
) -> Any:
    from gymnasium.envs.registration import load_env_creator

    entry = _task(env).entry_point
    cls = load_env_creator(entry) if isinstance(entry, str) else entry
    goal = never_goal if end_on == "operator" else None
    return cls(
        perception=perception,
        goal_test=goal,
        record_images=perception == "rendered",
        **dict(geometry or {}),
    )


def _write_episode(path: Path, task: Task, ep: TeleopEpisode, meta: dict[str, Any]) -> None:
    with EpisodeRecorder(
        path,
        state_type=str(task.state_type),
        state_names=task.state_names,
        step_period_s=STEP_PERIOD_S,
    ) as rec:
        for t in range(ep.steps):
            rec.record_step(
                ep.states[t],
                ep.actions[t],
                true_pose=ep.true_poses[t],
                image=ep.images[t] if ep.images else None,
                docked_after=ep.success and t == ep.steps - 1,
            )
        rec.add_metadata("dockrl.teleop", meta)


def _task_file_task(env: str | Path | Task) -> Task | None:
    """The task of ``env`` when it is a task file's (path or registered), else None."""
    if isinstance(env, Task):
        return env if env.definition is not None else None
    try:
        task = resolve_task(env, field="env")
    except EvaluationError as err:
        raise PipelineError(str(err)) from err
    return task if task.definition is not None else None


def record_demonstrations(
    env: str | Path | Task,
    out_dir: str | Path,
    options: TeleopOptions,
    *,
    progress: Progress | None = None,
) -> TeleopReport:
    """Tele-operate ``options.episodes`` episodes of ``env`` and write them to ``out_dir``.

    ``options`` (:class:`TeleopOptions`, checked on construction) says how
    many, from which starts, with how much operator noise and how often a
    start is retried. An ``out_dir`` that already holds ``.mcap`` files is
    refused (an ``ingest`` of the directory would mix them in) unless
    ``options.overwrite``, which deletes them first. Every report entry names
    its ``start_index`` when ``starts`` are given. ``progress`` gets a
    ``("teleop-sim", "attempts")`` event after every attempt, with its
    :class:`TeleopEpisode` as ``item`` (the total is known only without
    retries and ``until_kept``). Returns the report.

    ``env`` may be a task file (a path, or a registered task-file task): its
    operator then drives its env (:mod:`dockrl.pipeline.stages.teleop_task`;
    it starts from reset seeds, so ``starts`` is refused and ``n_episodes``
    required).
    """
    generic = _task_file_task(env)
    if generic is not None:
        if options.starts is not None or options.n_episodes is None:
            msg = (
                f"teleop-sim: starts: task {generic.id!r} starts from reset seeds; give n_episodes"
            )
            raise PipelineError(msg)
        from dockrl.pipeline.stages.teleop_task import record_task_demonstrations

        return record_task_demonstrations(generic, out_dir, options, progress=progress)
    env = str(env)
    task = _task(env)
    out = Path(out_dir)
    prepare_output(out, options.overwrite)
    sim = _make_env(env, options.perception, options.end_on, options.geometry)
    try:
        report = _Session(sim, task, env, out, options).run(progress)
    finally:
        sim.close()
    from dockrl.pipeline.stages.evaluate import write_summary

    try:
        report.topic_map.write_text(
            topic_map_toml(env, images=options.perception == "rendered"), encoding="utf-8"
        )
    except OSError as err:
        msg = f"{report.topic_map}: cannot write the topic map: {err.strerror}"
        raise PipelineError(msg) from err
    write_summary(out / REPORT, report.to_dict())  # NaN (nothing kept) as null
    return report


class _Schedule:
    """Which start each attempt uses, and when to stop.

    Retry mode (``starts`` without ``until_kept`` / ``keep_failed``): a start
    is attempted until one is kept or ``tries_per_start`` are made, then the
    next. ``until_kept``: attempts until ``n`` are kept (at most ``3 n + 10``).
    Else exactly ``n`` attempts, attempt ``i`` from start ``i`` (cycled).
    """

    def __init__(self, o: TeleopOptions) -> None:
        self.n = o.episodes
        self.until_kept = o.until_kept
        self.retry = o.starts is not None and not (o.until_kept or o.keep_failed)
        self.tries_per_start = o.tries_per_start
        self.max_attempts = 3 * self.n + 10 if o.until_kept else self.n
        if self.retry:
            self.max_attempts = o.tries_per_start * self.n
        self.fixed = not (self.retry or self.until_kept)  # the total is known
        self.attempt = -1  # the last attempt made
        self.start = self.tries = 0  # current start (retry mode) and attempts made from it

    def next_slot(self, kept: int) -> int | None:
        """The slot (start number, before cycling) of the next attempt, or None to stop."""
        if self.attempt + 1 >= self.max_attempts or (self.until_kept and kept >= self.n):
            return None
        if self.retry and self.start >= self.n:
            return None
        self.attempt += 1
        return self.start if self.retry else self.attempt

    def done(self, success: bool) -> None:
        """The attempt just made ended (kept a success or not)."""
        self.tries += 1
        if success or self.tries >= self.tries_per_start:
            self.start, self.tries = self.start + 1, 0


class _Session:
    """One ``record_demonstrations`` run on a docking env: attempts into a report."""

    def __init__(self, sim: Any, task: Task, env: str, out: Path, options: TeleopOptions) -> None:
        self.sim, self.task, self.env, self.out, self.o = sim, task, env, out, options
        noise = OperatorNoise(options.suboptimal_prob)
        self.operator = ExpertOperator(sim.scenario, noise=noise, hfov=sim.camera.hfov)
        self.report = TeleopReport(env=env, output=out, attempts=options.episodes)
        self.outcomes: Counter[str] = Counter()
        self.root = np.random.SeedSequence(options.seed)

    def run(self, progress: Progress | None) -> TeleopReport:
        """Make the attempts; the report with its counts (files written as kept)."""
        plan = _Schedule(self.o)
        total = plan.max_attempts if plan.fixed else None
        attempts = Tally(progress, "teleop-sim", "attempts", total=total)
        report = self.report
        while (slot := plan.next_slot(report.kept)) is not None:
            ep, key = self._attempt(plan.attempt, slot)
            plan.done(ep.success)
            message = f"attempt {plan.attempt}: {key} ({report.kept} kept)"
            attempts.advance(message=message, item=ep)
        report.attempts = plan.attempt + 1
        report.outcomes = dict(sorted(self.outcomes.items()))
        return report

    def _attempt(self, i: int, slot: int) -> tuple[TeleopEpisode, str]:
        """Attempt ``i`` from start ``slot``: its report entry, its file if kept."""
        o, report = self.o, self.report
        starts = o.starts
        ep_seed = attempt_seed(self.root, i)
        start = starts[slot % len(starts)] if starts is not None else None
        ep = teleoperate(
            self.sim, self.operator, seed=ep_seed, start=start, max_steps=o.max_steps,
            end_on=o.end_on,
        )  # fmt: skip
        key = ep.outcome if ep.abort_reason is None else f"{ep.outcome}:{ep.abort_reason}"
        self.outcomes[key] += 1
        report.suboptimal_actions += ep.suboptimal
        entry: dict[str, Any] = {
            "attempt": i,
            "seed": ep_seed,
            "start": [float(v) for v in ep.start],
            "outcome": ep.outcome,
            "abort_reason": ep.abort_reason,
            "steps": ep.steps,
            "suboptimal": ep.suboptimal,
            "file": None,
        }
        if starts is not None:
            entry["start_index"] = slot % len(starts)
        if ep.success or o.keep_failed:
            self._keep(i, entry, ep)
        report.episodes.append(entry)
        return ep, key

    def _keep(self, i: int, entry: dict[str, Any], ep: TeleopEpisode) -> None:
        """Write attempt ``i`` as ``episode_{i:04d}.mcap`` and enter it in the report."""
        o = self.o
        path = self.out / f"episode_{i:04d}.mcap"
        meta = {k: v for k, v in entry.items() if k != "file"}
        meta.update(
            env=self.env, perception=o.perception, suboptimal_prob=o.suboptimal_prob,
            end_on=o.end_on,
        )  # fmt: skip
        if o.geometry:
            meta["geometry"] = dict(o.geometry)
        if o.start_metadata is not None and "start_index" in entry:
            meta.update(o.start_metadata[entry["start_index"]])
        _write_episode(path, self.task, ep, meta)
        self.report.files.append(path)
        entry["file"] = path.name
        if ep.success:
            self.report.steps_kept.append(ep.steps)

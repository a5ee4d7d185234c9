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
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dockrl.errors import EvaluationError, PipelineError
from dockrl.evaluation.envs.docking.recorder import EpisodeRecorder, Topics
from dockrl.evaluation.envs.docking.robot import ACTIONS, NOMINAL, Pose
from dockrl.evaluation.envs.docking.scenario import GEOMETRY_KEYS
from dockrl.evaluation.envs.docking.teleop import (
    END_MODES,
    ExpertOperator,
    OperatorNoise,
    TeleopEpisode,
    never_goal,
    teleoperate,
)
from dockrl.evaluation.tasks.registry import PERCEPTIONS, Task, get_task, resolve_task
from dockrl.pipeline.stages.teleop_common import (
    REPORT,
    STEP_PERIOD_S,
    TeleopReport,
    attempt_seed,
    prepare_output,
)
from dockrl.progress import Progress, Tally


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
    lines = [
        f"fps = {round(1.0 / STEP_PERIOD_S)}",
        'robot_type = "nao-sim"',
        f"task = {q(task.task_text)}",
        "environment_state = true  # no camera: observation.environment_state = the state",
        "",
        "[episodes]",
        'split = "file"',
        "",
        "[clock]",
        f"topic = {q(t.action)}",
        "",
        "[state]",
        f"topic = {q(t.state)}",
        "fields = [" + ", ".join(q(n) for n in task.state_names) + "]",
        "max_age = 0.1",
    ]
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
    extra = dict(geometry or {})
    unknown = sorted(set(extra) - set(GEOMETRY_KEYS))
    if unknown:
        msg = f"teleop-sim: geometry: {unknown[0]}: unknown key (known: {', '.join(GEOMETRY_KEYS)})"
        raise PipelineError(msg)
    try:
        return cls(
            perception=perception,
            goal_test=goal,
            record_images=perception == "rendered",
            **extra,
        )
    except EvaluationError as err:
        msg = f"teleop-sim: geometry: {err}"
        raise PipelineError(msg) from err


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
    n_episodes: int | None,
    out_dir: str | Path,
    *,
    seed: int | None = 0,
    perception: str = "analytic",
    starts: Sequence[Pose] | None = None,
    suboptimal_prob: float = 0.1,
    keep_failed: bool = False,
    max_steps: int = 80,
    until_kept: bool = False,
    end_on: str = "perception",
    overwrite: bool = False,
    progress: Progress | None = None,
    tries_per_start: int = 3,
    start_metadata: Sequence[dict[str, Any]] | None = None,
    geometry: Mapping[str, float] | None = None,
) -> TeleopReport:
    """Tele-operate ``n_episodes`` episodes of ``env`` and write them to ``out_dir``.

    ``starts`` fixes the start poses (cycled; ``n_episodes=None`` means one
    episode per start); a discarded attempt is redone from the same start
    (new seed) up to ``tries_per_start`` attempts in all, as an operator asked
    for a demonstration from a given pose would (not with ``keep_failed`` or
    ``until_kept``). With ``until_kept`` it keeps attempting until
    ``n_episodes`` demonstrations are kept (at most ``3 n + 10`` attempts).
    An ``out_dir`` that already holds ``.mcap`` files is refused (an
    ``ingest`` of the directory would mix them in) unless ``overwrite``,
    which deletes them first. ``start_metadata`` (one dict per start) is
    added to the recording's ``dockrl.teleop`` metadata (e.g. the refine
    loop's take-over provenance); every report entry names its ``start_index``
    when ``starts`` are given. ``progress`` gets a ``("teleop-sim", "attempts")``
    event after every attempt, with its :class:`TeleopEpisode` as ``item``
    (the total is known only without retries and ``until_kept``). Returns the
    report.

    ``env`` may be a task file (a path, or a registered task-file task): its
    operator then drives its env (:mod:`dockrl.pipeline.stages.teleop_task`;
    ``starts``, ``perception`` and ``end_on`` are the docking tasks' only).
    ``geometry`` (docking tasks): the station's marker geometry, the docking
    envs' ``marker_size`` / ``marker_spacing`` / ``marker_offset_y`` (m); given,
    it is recorded in every episode's metadata.
    """
    generic = _task_file_task(env)
    if generic is not None:
        if starts is not None or n_episodes is None:
            msg = (
                f"teleop-sim: starts: task {generic.id!r} starts from reset seeds; give n_episodes"
            )
            raise PipelineError(msg)
        from dockrl.pipeline.stages.teleop_task import record_task_demonstrations

        return record_task_demonstrations(
            generic,
            n_episodes,
            out_dir,
            seed=seed,
            suboptimal_prob=suboptimal_prob,
            keep_failed=keep_failed,
            max_steps=generic.definition.max_episode_steps or max_steps,  # type: ignore[union-attr]
            until_kept=until_kept,
            overwrite=overwrite,
            progress=progress,
        )
    env = str(env)
    task = _task(env)
    if perception not in PERCEPTIONS:
        msg = (
            f"teleop-sim: perception: unknown mode {perception!r} (known: {', '.join(PERCEPTIONS)})"
        )
        raise PipelineError(msg)
    if n_episodes is None:
        if starts is None:
            msg = "teleop-sim: n_episodes: required without starts"
            raise PipelineError(msg)
        n_episodes = len(starts)
    if n_episodes < 1:
        msg = f"teleop-sim: n_episodes: must be >= 1, got {n_episodes}"
        raise PipelineError(msg)
    if starts is not None and len(starts) == 0:
        msg = "teleop-sim: starts: no start poses"
        raise PipelineError(msg)
    try:
        noise = OperatorNoise(suboptimal_prob)
    except EvaluationError as err:
        msg = f"teleop-sim: suboptimal_prob: {err}"
        raise PipelineError(msg) from err
    out = Path(out_dir)
    prepare_output(out, overwrite)
    if end_on not in END_MODES:
        msg = f"teleop-sim: end_on: expected one of {', '.join(END_MODES)}, got {end_on!r}"
        raise PipelineError(msg)
    sim = _make_env(env, perception, end_on, geometry)
    operator = ExpertOperator(sim.scenario, noise=noise, hfov=sim.camera.hfov)
    report = TeleopReport(env=env, output=out, attempts=n_episodes)
    outcomes: Counter[str] = Counter()
    root = np.random.SeedSequence(seed)
    max_attempts = 3 * n_episodes + 10 if until_kept else n_episodes
    retry = starts is not None and not (until_kept or keep_failed)
    if retry:
        if not isinstance(tries_per_start, int) or tries_per_start < 1:
            msg = f"teleop-sim: tries_per_start: must be an integer >= 1, got {tries_per_start!r}"
            raise PipelineError(msg)
        max_attempts = tries_per_start * n_episodes
    k = tries = 0  # current start (retry mode) and attempts made from it
    fixed = not (retry or until_kept)
    attempts = Tally(progress, "teleop-sim", "attempts", total=max_attempts if fixed else None)
    try:
        i = -1
        while i + 1 < max_attempts and not (until_kept and report.kept >= n_episodes):
            if retry and k >= n_episodes:
                break
            i += 1
            ep_seed = attempt_seed(root, i)
            slot = k if retry else i
            start = starts[slot % len(starts)] if starts is not None else None
            ep = teleoperate(
                sim, operator, seed=ep_seed, start=start, max_steps=max_steps, end_on=end_on
            )
            key = ep.outcome if ep.abort_reason is None else f"{ep.outcome}:{ep.abort_reason}"
            outcomes[key] += 1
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
            if ep.success or keep_failed:
                path = out / f"episode_{i:04d}.mcap"
                meta = {k: v for k, v in entry.items() if k != "file"}
                meta.update(
                    env=env, perception=perception, suboptimal_prob=suboptimal_prob, end_on=end_on
                )
                if geometry:
                    meta["geometry"] = {k: float(v) for k, v in geometry.items()}
                if start_metadata is not None and starts is not None:
                    meta.update(start_metadata[slot % len(starts)])
                _write_episode(path, task, ep, meta)
                report.files.append(path)
                entry["file"] = path.name
                if ep.success:
                    report.steps_kept.append(ep.steps)
            report.episodes.append(entry)
            tries += 1
            if ep.success or tries >= tries_per_start:
                k, tries = k + 1, 0
            attempts.advance(message=f"attempt {i}: {key} ({report.kept} kept)", item=ep)
    finally:
        sim.close()
    report.attempts = i + 1
    report.outcomes = dict(sorted(outcomes.items()))
    from dockrl.pipeline.stages.evaluate import write_summary

    try:
        report.topic_map.write_text(
            topic_map_toml(env, images=perception == "rendered"), encoding="utf-8"
        )
    except OSError as err:
        msg = f"{report.topic_map}: cannot write the topic map: {err.strerror}"
        raise PipelineError(msg) from err
    write_summary(out / REPORT, report.to_dict())  # NaN (nothing kept) as null
    return report

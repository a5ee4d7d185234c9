"""Stage ``teleop-sim`` on a task file: the file's operator drives its env, recorded as MCAP.

The operator (``[operator] function``: observation, info -> an action label)
acts after every reset and step; with probability ``suboptimal_prob`` a
different label is sent instead (operator noise, counted in the report). Every
episode becomes one ROS 2 MCAP file through the same
:class:`~dockrl.evaluation.envs.docking.recorder.EpisodeRecorder` the docking
tasks use, with the topics of :data:`TOPICS`, and ``topic_map.toml`` beside the
files tells ``dockrl ingest`` how to read them, so demonstrations take the
path real recordings take. ``task.toml`` (the task file's content) and
``teleop_report.json`` (whose ``task`` key ingest copies into the dataset's
sidecar) are written beside them too.

Attempt *i* resets the env with seed :func:`~dockrl.pipeline.stages.teleop.attempt_seed`
and writes ``episode_{i:04d}.mcap``; only successes are kept unless ``keep_failed``.

>>> print(task_topic_map(("position", "velocity"), ("LEFT", "RIGHT"), "t").splitlines()[13])
fields = ["position", "velocity"]
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dockrl.errors import PipelineError, TaskFileError
from dockrl.evaluation.envs.docking.recorder import EpisodeRecorder, Topics
from dockrl.evaluation.tasks.gym_task import TaskEnv, load_object
from dockrl.evaluation.tasks.registry import Task, task_record_of
from dockrl.evaluation.tasks.task_file import HUMAN, TaskDefinition
from dockrl.io.jsonio import read_json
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

#: The topics of a task's recordings (state, action label, success flag).
TOPICS = Topics(state="/task/state", action="/task/action", docked="/task/success")
#: ROS type of the recorded state message (one float64 per state name).
STATE_TYPE = "dockrl_msgs/msg/TaskState"
#: The task file's copy written beside the recordings.
TASK_FILE = "task.toml"


def task_topic_map(names: Sequence[str], actions: Sequence[str], task_text: str) -> str:
    """The ingest topic map (docs/topic-map.md) of a task's recordings."""
    q = json.dumps
    lines = topic_map_head("gymnasium", task_text, TOPICS.action, TOPICS.state, names)
    lines += [
        "",
        "[action]",
        f"topic = {q(TOPICS.action)}",
        'field = "data"',
        "names = [" + ", ".join(q(a) for a in actions) + "]",
        "",
        "[success]",
        f"topic = {q(TOPICS.docked)}",
        'field = "data"',
        "",
    ]
    return "\n".join(lines)


def operator_of(d: TaskDefinition) -> Any:
    """The task file's operator function; ``human`` or none is an error here."""
    if d.operator is None or d.operator == HUMAN:
        what = "is 'human'" if d.operator == HUMAN else "is missing"
        msg = f"{d.source}: operator.function: {what}; teleop-sim needs a function to act"
        raise TaskFileError(msg)
    return load_object(d.operator, d.base_dir, d.source, "operator.function")


class _Episode:
    """One attempt's frames (state before each action, the label sent) and its end."""

    def __init__(self) -> None:
        self.states: list[list[float]] = []
        self.actions: list[str] = []
        self.outcome = "aborted"
        self.abort_reason: str | None = None
        self.suboptimal = 0


def _label(operator: Any, d: TaskDefinition, obs: Any, info: Any, where: str) -> str:
    try:
        label = operator(obs, dict(info))
    except Exception as err:
        msg = f"{d.source}: operator.function: {d.operator} raised {err!r} ({where})"
        raise TaskFileError(msg) from err
    if label not in d.actions:
        msg = (
            f"{d.source}: operator.function: returned {label!r} ({where}), not one of the"
            f" action labels {list(d.action_names)}"
        )
        raise TaskFileError(msg)
    return str(label)


def operate(
    env: TaskEnv,
    operator: Any,
    seed: int,
    *,
    max_steps: int,
    suboptimal_prob: float,
    where: str,
) -> _Episode:
    """Run one tele-operated episode from ``env.reset(seed=seed)``."""
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    return drive(env, operator, obs, info, rng, suboptimal_prob, max_steps, where)


def drive(
    env: TaskEnv,
    operator: Any,
    obs: Any,
    info: Any,
    rng: np.random.Generator,
    noise: float,
    max_steps: int,
    where: str,
) -> _Episode:
    """The operator drives ``env`` from ``obs`` until the episode ends (or ``max_steps``);
    with probability ``noise`` a step takes another label (counted as suboptimal)."""
    d = env.definition
    names = list(d.action_names)
    ep = _Episode()
    for t in range(max_steps):
        label = _label(operator, d, obs, info, f"{where}, step {t}")
        if len(names) > 1 and rng.random() < noise:
            label = str(rng.choice([n for n in names if n != label]))
            ep.suboptimal += 1
        ep.states.append(env.to_state(obs).tolist())
        ep.actions.append(label)
        obs, _r, terminated, truncated, info = env.step(names.index(label))
        if terminated or truncated:
            ep.outcome = str(info.get("outcome", "aborted"))
            ep.abort_reason = info.get("abort_reason")
            return ep
    ep.abort_reason = "max_steps"
    return ep


def _write(path: Path, d: TaskDefinition, ep: _Episode, meta: dict[str, Any]) -> None:
    with EpisodeRecorder(
        path,
        state_type=STATE_TYPE,
        state_names=d.state_names,
        step_period_s=STEP_PERIOD_S,
        topics=TOPICS,
    ) as rec:
        last = len(ep.actions) - 1
        for t, (state, action) in enumerate(zip(ep.states, ep.actions, strict=True)):
            rec.record_step(state, action, docked_after=ep.outcome == "success" and t == last)
        rec.add_metadata("dockrl.teleop", meta)


def _definition(task: Task) -> TaskDefinition:
    """The task's definition (a task file's task only)."""
    d = task.definition
    if d is None:
        msg = f"teleop-sim: task {task.id!r} is not a task file's"
        raise PipelineError(msg)
    return d


def _entry(attempt: int, seed: int, ep: _Episode) -> dict[str, Any]:
    """The report entry of one attempt (``file`` None until it is kept)."""
    return {
        "attempt": attempt,
        "seed": seed,
        "start": ep.states[0] if ep.states else [],
        "outcome": ep.outcome,
        "abort_reason": ep.abort_reason,
        "steps": len(ep.actions),
        "suboptimal": ep.suboptimal,
        "file": None,
    }


def _keep(report: TeleopReport, entry: dict[str, Any], path: Path, ep: _Episode) -> None:
    report.files.append(path)
    entry["file"] = path.name
    if ep.outcome == "success":
        report.steps_kept.append(len(ep.actions))


def record_task_demonstrations(
    task: Task,
    out_dir: str | Path,
    options: TeleopOptions,
    *,
    progress: Progress | None = None,
) -> TeleopReport:
    """Tele-operate ``options.n_episodes`` episodes of a task file's task into ``out_dir``.

    ``options.until_kept`` keeps attempting (at most ``3 n + 10`` attempts)
    until ``n_episodes`` demonstrations are kept; an episode is cut after the
    task file's ``max_episode_steps``, else ``options.max_steps``
    (``starts``, ``perception``, ``end_on`` and ``tries_per_start`` are the
    docking tasks' and ignored). Everything is checked (operator importable,
    env made, the first state read) before any file is written.
    """
    d = _definition(task)
    if options.n_episodes is None:
        msg = f"teleop-sim: n_episodes: required (task {task.id!r} starts from reset seeds)"
        raise PipelineError(msg)
    n, until_kept = options.n_episodes, options.until_kept
    max_steps = d.max_episode_steps or options.max_steps
    operator = operator_of(d)
    env = TaskEnv(d)
    out = Path(out_dir)
    report = TeleopReport(env=task.id, output=out, attempts=n)
    outcomes: Counter[str] = Counter()
    root = np.random.SeedSequence(options.seed)
    max_attempts = 3 * n + 10 if until_kept else n
    attempts = Tally(progress, "teleop-sim", "attempts", total=None if until_kept else n)
    pending: list[tuple[Path, _Episode, dict[str, Any]]] = []
    try:
        i = -1
        while i + 1 < max_attempts and not (until_kept and report.kept >= n):
            i += 1
            ep_seed = attempt_seed(root, i)
            where = f"attempt {i}, reset seed {ep_seed}"
            ep = operate(
                env, operator, ep_seed, max_steps=max_steps,
                suboptimal_prob=options.suboptimal_prob, where=where,
            )  # fmt: skip
            key = ep.outcome if ep.abort_reason is None else f"{ep.outcome}:{ep.abort_reason}"
            outcomes[key] += 1
            entry = _entry(i, ep_seed, ep)
            if (ep.outcome == "success" or options.keep_failed) and ep.actions:
                path = out / f"episode_{i:04d}.mcap"
                meta = {k: v for k, v in entry.items() if k != "file"}
                meta.update(env=task.id, task=d.name, suboptimal_prob=options.suboptimal_prob)
                pending.append((path, ep, meta))
                _keep(report, entry, path, ep)
            report.suboptimal_actions += ep.suboptimal
            report.episodes.append(entry)
            attempts.advance(message=f"attempt {i}: {key} ({report.kept} kept)", item=ep)
    finally:
        env.close()
    report.attempts = i + 1
    report.outcomes = dict(sorted(outcomes.items()))
    _finish(out, options.overwrite, d, pending, report, task_record_of(task))
    return report


def _finish(
    out: Path,
    overwrite: bool,
    d: TaskDefinition,
    pending: list[tuple[Path, _Episode, dict[str, Any]]],
    report: TeleopReport,
    record: dict[str, Any],
) -> None:
    """Write the recordings, topic map, task copy and report (after every episode ran)."""
    from dockrl.pipeline.stages.evaluate import write_summary

    prepare_output(out, overwrite)
    for path, ep, meta in pending:
        _write(path, d, ep, meta)
    try:
        report.topic_map.write_text(
            task_topic_map(d.state_names, d.action_names, d.description or d.name),
            encoding="utf-8",
        )
        (out / TASK_FILE).write_text(d.text, encoding="utf-8")
    except OSError as err:
        msg = f"{out}: cannot write the topic map / task file: {err.strerror}"
        raise PipelineError(msg) from err
    data = report.to_dict()
    data["task"] = record
    data["task_file"] = TASK_FILE
    write_summary(out / REPORT, data)


def recordings_task(inputs: Sequence[str | Path], task: str | Path | None) -> dict[str, Any] | None:
    """The sidecar ``task`` record of an ingest: ``task`` (a task file or id) when
    given, else the ``task`` of the first ``teleop_report.json`` in an input directory
    (what :func:`record_task_demonstrations` writes), else None."""
    from dockrl.evaluation.tasks.registry import resolve_task

    if task is not None:
        return task_record_of(resolve_task(task, field="task"))
    for item in inputs:
        report = Path(item) / REPORT
        if not report.is_file():
            continue
        data = read_json(report, PipelineError, "teleop report")
        record = data.get("task") if isinstance(data, dict) else None
        if isinstance(record, dict):
            return record
    return None

"""Outcomes of runs recorded on the robot (``dockrl evaluate POLICY --runs DIR --topic-map MAP``).

A robot without a simulator is evaluated from its own recordings: each run
(an MCAP file or a bag; one episode per file, or as the map's
``[episodes] split`` says) is read through the ingest path
(:func:`dockrl.pipeline.stages.ingest_read.file_events`: the same topic map, as-of
sync and drop rules; camera topics are not decoded) and scored:

- **success** is the run's ``[success]`` topic at its end (the latest
  message, as ingest stores ``next.success``); a map without ``[success]``
  needs ``reward_threshold`` and a ``[reward]`` topic: success is a return
  (sum of the frames' rewards) of at least the threshold;
- every other run is **aborted** (reason ``no success``); a robot has no
  false-positive detector, so that row is always 0.

The summary has the keys of the simulator's (``dockrl evaluate --json``:
counts, rates, 95% Wilson intervals, steps on success, where ``steps`` are
a run's frames). With the policy that drove the runs, every frame's state
is also checked for *unlearnt* (all action values equal): the first such
frame of a failed run, else the frames just before its end, are what
``dockrl refine --runs`` asks the operator to take over from
(:func:`dockrl.pipeline.refine.robot.runs_outcomes`).

Memory is flat in run length: a run keeps its counts, the first unlearnt
frame and a window of its last ``keep`` frames, never all its frames.
"""

from __future__ import annotations

import collections
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.datasets.recordings.topic_map import TopicMap
from dockrl.errors import PipelineError
from dockrl.evaluation.envs.outcome import OUTCOMES
from dockrl.evaluation.metrics import step_stats, wilson_interval
from dockrl.io.outputs import refuse_existing

FloatArray = NDArray[np.float64]
#: ``out_dir`` files
SUMMARY, RUNS = "summary.json", "runs.jsonl"
NO_SUCCESS = "no success"


@dataclass(frozen=True)
class Frame:
    """One frame of a run: its index, the continuous state and the action label."""

    index: int
    state: tuple[float, ...]
    action: str
    unlearnt: bool


@dataclass
class RobotRun:
    """One recorded run: where it came from, how it ended, and the frames take-over needs.

    ``window`` holds the first unlearnt frame and the one after it, or (when
    no frame before the last was unlearnt) the last ``keep`` frames.
    """

    file: str
    episode: int
    frames: int
    success: bool
    reward: float
    first_unlearnt: int | None
    start: tuple[float, ...]
    window: tuple[Frame, ...] = ()

    @property
    def outcome(self) -> str:
        return "success" if self.success else "aborted"

    def to_dict(self) -> dict[str, Any]:
        return {
            "file": self.file,
            "episode": self.episode,
            "outcome": self.outcome,
            "frames": self.frames,
            "return": self.reward,
            "first_unlearnt_frame": self.first_unlearnt,
            "start": [None if math.isnan(v) else v for v in self.start],
        }


@dataclass
class RunsEvaluation:
    """The scored runs and the summary of their outcomes."""

    runs: list[RobotRun]
    source: str = "robot runs"
    files: list[str] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        """The outcome table: the keys of the simulator's evaluation summary."""
        n = len(self.runs)
        out: dict[str, Any] = {"env": self.source, "episodes": n}
        for name in OUTCOMES:
            k = sum(r.outcome == name for r in self.runs)
            out[name] = k
            out[f"{name}_rate"] = k / n if n else math.nan
            out[f"{name}_ci"] = list(wilson_interval(k, n))
        failed = n - out["success"]
        out["abort_reasons"] = {NO_SUCCESS: failed} if failed else {}
        stats = step_stats([r.frames for r in self.runs if r.success])
        out["mean_steps_success"] = stats.mean
        out["std_steps_success"] = stats.std
        out["ci95_steps_success"] = stats.ci95
        return out


def check_runs_map(
    tmap: TopicMap, state_names: Sequence[str], reward_threshold: float | None
) -> None:
    """PipelineError naming the map and key when runs cannot be scored with it."""
    if tmap.success is None and reward_threshold is None:
        msg = (
            f"{tmap.source}: success: missing (robot runs are scored by their [success] "
            "topic, or by --reward-threshold with a [reward] topic)"
        )
        raise PipelineError(msg)
    if tmap.success is None and tmap.reward is None:
        msg = f"{tmap.source}: reward: missing (--reward-threshold needs a [reward] topic)"
        raise PipelineError(msg)
    if tuple(tmap.state.names) != tuple(state_names):
        msg = (
            f"{tmap.source}: state: components {list(tmap.state.names)} are not the "
            f"policy's state {list(state_names)}"
        )
        raise PipelineError(msg)
    if tmap.action.vector:
        msg = f"{tmap.source}: action: a vector action; robot runs need action labels (names)"
        raise PipelineError(msg)


class _Scorer:
    """Accumulates one episode's frames (flat memory: counts and two small windows)."""

    def __init__(self, policy: Any, names: tuple[str, ...], keep: int) -> None:
        self.policy, self.names = policy, names
        self.tail: collections.deque[Frame] = collections.deque(maxlen=max(2, keep))
        self.reset()

    def reset(self) -> None:
        self.frames, self.reward = 0, 0.0
        self.start: tuple[float, ...] = ()
        self.unlearnt_at: list[Frame] = []
        self.tail.clear()

    def add(self, frame: dict[str, Any]) -> None:
        state = np.asarray(frame["observation.state"], dtype=np.float64)
        q = np.asarray(self.policy.q_values(state), dtype=np.float64)
        idx = int(np.asarray(frame["action"]).reshape(-1)[0])
        label = self.names[idx] if 0 <= idx < len(self.names) else str(idx)
        f = Frame(self.frames, tuple(float(v) for v in state), label, bool(np.all(q == q[0])))
        if self.frames == 0:
            self.start = f.state
        if len(self.unlearnt_at) == 1 or (not self.unlearnt_at and f.unlearnt):
            self.unlearnt_at.append(f)
        self.tail.append(f)
        self.frames += 1
        self.reward += float(np.asarray(frame["next.reward"]).reshape(-1)[0])

    def finish(self, file: str, episode: int, success: bool) -> RobotRun:
        window = tuple(self.unlearnt_at) if len(self.unlearnt_at) == 2 else tuple(self.tail)
        first = self.unlearnt_at[0].index if self.unlearnt_at else None
        return RobotRun(file, episode, self.frames, success, self.reward, first, self.start, window)


def score_runs(
    runs: Sequence[str | Path],
    tmap: TopicMap,
    policy: Any,
    *,
    reward_threshold: float | None = None,
    keep: int = 4,
) -> RunsEvaluation:
    """Read and score every run under ``runs`` (files or directories) with ``policy``."""
    from dockrl.pipeline.stages.ingest import expand_inputs
    from dockrl.pipeline.stages.ingest_read import file_events

    names = tuple(policy.discretizer.names)
    check_runs_map(tmap, names, reward_threshold)
    light = replace(tmap, cameras=())  # outcomes need no images
    files = [str(p) for p in expand_inputs(list(runs))]
    scorer = _Scorer(policy, tuple(policy.action_names), keep)
    out: list[RobotRun] = []
    for path in files:
        scorer.reset()
        for kind, payload in file_events(path, light):
            if kind == "error":
                raise payload
            if kind == "frame":
                scorer.add(payload[0])
            elif kind == "end":
                ok = bool(payload.success) if tmap.success is not None else False
                if tmap.success is None and reward_threshold is not None:
                    ok = scorer.reward >= reward_threshold
                if scorer.frames:
                    out.append(scorer.finish(path, int(payload.episode), ok))
                scorer.reset()
    if not out:
        msg = f"{files[0] if files else 'runs'}: runs: no frames in any run (check the topic map)"
        raise PipelineError(msg)
    return RunsEvaluation(out, files=files)


@dataclass
class RunsOutput:
    """What :func:`evaluate_runs` produced."""

    evaluation: RunsEvaluation
    summary: dict[str, Any]
    output: Path | None = None
    json_path: Path | None = None


def _write_json(path: Path, data: Any) -> Path:
    from dockrl.pipeline.stages.evaluate import write_summary

    return write_summary(path, data)


def evaluate_runs(
    policy_dir: str | Path,
    runs: Sequence[str | Path],
    topic_map: str | Path,
    *,
    reward_threshold: float | None = None,
    out_dir: str | Path | None = None,
    json_path: str | Path | None = None,
    overwrite: bool = False,
) -> RunsOutput:
    """Score robot ``runs`` of ``policy_dir`` and write ``summary.json`` and ``runs.jsonl``.

    Outputs are refused before any work when they exist (unless
    ``overwrite``) and written only after every run was scored.
    """
    from dockrl.datasets.recordings.topic_map import load_topic_map
    from dockrl.training.policy import Policy

    out = refuse_existing(out_dir, overwrite) if out_dir is not None else None
    jp = refuse_existing(json_path, overwrite) if json_path is not None else None
    policy = Policy.load(policy_dir)
    ev = score_runs(runs, load_topic_map(topic_map), policy, reward_threshold=reward_threshold)
    summary = {**ev.summary(), "policy": str(policy_dir), "topic_map": str(topic_map)}
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        lines = "".join(json.dumps(r.to_dict()) + "\n" for r in ev.runs)
        (out / RUNS).write_text(lines, encoding="utf-8")
        _write_json(out / SUMMARY, summary)
    if jp is not None:
        _write_json(jp, summary)
    return RunsOutput(ev, summary, out, jp)

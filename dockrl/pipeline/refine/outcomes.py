"""What the refinement loop measures: evaluations on held-out starts, arm comparisons.

- :class:`EpisodeOutcomes`: one evaluation (start poses, outcomes, step
  counts, and for failed episodes the visited states :class:`EpisodePath`
  that take-over demonstrations start from).
- :func:`evaluation_row`: one report row per (arm, iteration) with Wilson
  95% intervals; :func:`paired_columns` adds the paired difference to the
  control arm on the same held-out starts (common random numbers, Newcombe's
  interval, :func:`dockrl.evaluation.metrics.paired_difference`).
- :func:`demos_to_target`: demonstrations added when an arm first reaches
  the target success rate (None if never).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.errors import PipelineError
from dockrl.evaluation.envs.outcome import OUTCOMES
from dockrl.evaluation.metrics import paired_difference, step_stats, wilson_interval

__all__ = ["OUTCOMES", "DatasetSummary", "EpisodeOutcomes", "EpisodePath"]

FloatArray = NDArray[np.float64]


def _nan_list(row: Sequence[float]) -> list[float | None]:
    return [None if not math.isfinite(float(v)) else float(v) for v in row]


@dataclass(frozen=True)
class EpisodePath:
    """The states one evaluation episode visited: ``steps + 1`` rows each.

    ``poses`` are true poses, ``perceived`` the states the policy saw (NaN =
    absent), ``unlearnt[t]`` whether all action values were equal at state
    ``t`` (the policy acted at random there), ``actions[t]`` what it did,
    ``lost[t]`` whether the robot saw none of the landmarks at state ``t``
    (empty: never lost).
    """

    poses: FloatArray
    perceived: FloatArray
    actions: tuple[str, ...]
    unlearnt: tuple[bool, ...]
    lost: tuple[bool, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.actions) + 1
        if self.poses.shape[0] != n or self.perceived.shape[0] != n or len(self.unlearnt) != n:
            msg = (
                f"evaluation: path: need steps + 1 = {n} poses/states/flags, got "
                f"{self.poses.shape[0]}/{self.perceived.shape[0]}/{len(self.unlearnt)}"
            )
            raise PipelineError(msg)
        if self.lost and len(self.lost) != n:
            msg = f"evaluation: path: lost: need {n} flags, got {len(self.lost)}"
            raise PipelineError(msg)

    @property
    def steps(self) -> int:
        """Number of actions taken."""
        return len(self.actions)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (NaN as null; ``from_dict`` inverts it)."""
        return {
            "poses": self.poses.tolist(),
            "perceived": [_nan_list(r) for r in self.perceived.tolist()],
            "actions": list(self.actions),
            "unlearnt": list(self.unlearnt),
            "lost": list(self.lost),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EpisodePath:
        """Inverse of :meth:`to_dict`."""
        perceived = [[math.nan if v is None else v for v in r] for r in d["perceived"]]
        n = len(d["actions"]) + 1
        return cls(
            np.asarray(d["poses"], dtype=np.float64).reshape(n, -1),
            np.asarray(perceived, dtype=np.float64).reshape(n, -1),
            tuple(str(a) for a in d["actions"]),
            tuple(bool(u) for u in d["unlearnt"]),
            tuple(bool(u) for u in d.get("lost", ())),
        )


@dataclass(frozen=True)
class EpisodeOutcomes:
    """Per-episode start, outcome and step count of one evaluation.

    ``starts`` are in the workspace's coordinates (the failure grid's),
    ``poses`` (optional) the env start poses they stand for -- the held-out
    starts every later evaluation re-uses; ``paths`` maps a failed episode's
    index to its :class:`EpisodePath` (needed by take-over).
    """

    starts: FloatArray
    outcomes: tuple[str, ...]
    steps: tuple[int, ...]
    poses: FloatArray | None = None
    paths: dict[int, EpisodePath] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.outcomes)
        np_ = n if self.poses is None else self.poses.shape[0]
        if self.starts.shape[0] != n or len(self.steps) != n or np_ != n:
            msg = (
                f"evaluation: starts/outcomes/steps/poses: need one per episode, got "
                f"{self.starts.shape[0]}/{n}/{len(self.steps)}/{np_}"
            )
            raise PipelineError(msg)
        bad = sorted(set(self.outcomes) - set(OUTCOMES))
        if bad:
            msg = f"evaluation: outcome: need one of {OUTCOMES}, got {bad}"
            raise PipelineError(msg)
        out_of_range = sorted(i for i in self.paths if not 0 <= i < n)
        if out_of_range:
            msg = f"evaluation: paths: episode {out_of_range[0]} out of range (n = {n})"
            raise PipelineError(msg)

    def count(self, outcome: str) -> int:
        """Number of episodes that ended with ``outcome``."""
        return sum(o == outcome for o in self.outcomes)

    @property
    def success_rate(self) -> float:
        """Fraction of episodes that succeeded (NaN for none)."""
        return self.count("success") / len(self.outcomes) if self.outcomes else math.nan

    def failed(self) -> list[int]:
        """Indices of the episodes that aborted or ended in a false positive."""
        return [i for i, o in enumerate(self.outcomes) if o != "success"]

    def failed_starts(self) -> FloatArray:
        """Start poses of the episodes that aborted or ended in a false positive."""
        sel = np.array([o != "success" for o in self.outcomes], dtype=bool)
        return self.starts[sel] if len(sel) else self.starts[:0]

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (``from_dict`` inverts it)."""
        d: dict[str, Any] = {
            "starts": self.starts.tolist(),
            "outcomes": list(self.outcomes),
            "steps": list(self.steps),
        }
        if self.poses is not None:
            d["poses"] = self.poses.tolist()
        if self.paths:
            d["paths"] = {str(i): p.to_dict() for i, p in sorted(self.paths.items())}
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EpisodeOutcomes:
        """Inverse of :meth:`to_dict`."""
        n = len(d["outcomes"])
        starts = np.asarray(d["starts"], dtype=np.float64).reshape(n, -1)
        poses = d.get("poses")
        return cls(
            starts,
            tuple(d["outcomes"]),
            tuple(int(s) for s in d["steps"]),
            None if poses is None else np.asarray(poses, dtype=np.float64).reshape(n, -1),
            {int(i): EpisodePath.from_dict(p) for i, p in (d.get("paths") or {}).items()},
        )


@dataclass(frozen=True)
class DatasetSummary:
    """Size and state coverage (fraction of discrete states visited) of a dataset."""

    episodes: int
    frames: int
    coverage: float


def evaluation_row(
    arm: str,
    iteration: int,
    revision: str,
    demos: int,
    summary: DatasetSummary,
    result: EpisodeOutcomes,
    policy: str,
) -> dict[str, Any]:
    """One report row: dataset size and coverage, outcome rates with Wilson 95% intervals.

    >>> r = evaluation_row("takeover", 0, "abc", 0, DatasetSummary(3, 30, 0.1),
    ...     EpisodeOutcomes(np.zeros((2, 1)), ("success", "aborted"), (5, 9)), "p")
    >>> r["success"], r["aborted"], r["success_rate"], r["mean_steps"]
    (1, 1, 0.5, 5.0)
    """
    n = len(result.outcomes)
    row: dict[str, Any] = {
        "arm": arm,
        "iteration": iteration,
        "revision": revision,
        "policy": policy,
        "demos_added": demos,
        "episodes": summary.episodes,
        "frames": summary.frames,
        "coverage": summary.coverage,
        "n_eval": n,
    }
    for outcome in OUTCOMES:
        k = result.count(outcome)
        row[outcome] = k
        row[f"{outcome}_rate"] = k / n
        row[f"{outcome}_ci"] = list(wilson_interval(k, n))
    ok_steps = [s for s, o in zip(result.steps, result.outcomes, strict=True) if o == "success"]
    row["mean_steps"] = step_stats(ok_steps).mean
    return row


def paired_columns(
    arm: EpisodeOutcomes, control: EpisodeOutcomes, control_arm: str
) -> dict[str, Any]:
    """Row columns: success difference to ``control`` on the same starts, 95% interval.

    >>> a = EpisodeOutcomes(np.zeros((2, 1)), ("success", "success"), (1, 1))
    >>> c = EpisodeOutcomes(np.zeros((2, 1)), ("success", "aborted"), (1, 1))
    >>> paired_columns(a, c, "random")["diff_vs_control"]
    0.5
    """
    if len(arm.outcomes) != len(control.outcomes):
        msg = (
            f"evaluation: paired difference: the arms were evaluated on {len(arm.outcomes)} "
            f"and {len(control.outcomes)} starts (need the same held-out starts)"
        )
        raise PipelineError(msg)
    d = paired_difference(
        [o == "success" for o in arm.outcomes], [o == "success" for o in control.outcomes]
    )
    return {
        "control_arm": control_arm,
        "diff_vs_control": d.diff,
        "diff_ci": [d.low, d.high],
        "diff_wins": d.wins,
        "diff_losses": d.losses,
    }


def demos_to_target(rows: Sequence[dict[str, Any]], target: float) -> int | None:
    """``demos_added`` of the first row (by iteration) with ``success_rate >= target``.

    >>> rows = [{"iteration": 0, "demos_added": 0, "success_rate": 0.7},
    ...         {"iteration": 1, "demos_added": 5, "success_rate": 0.92}]
    >>> demos_to_target(rows, 0.9), demos_to_target(rows, 0.95)
    (5, None)
    """
    for row in sorted(rows, key=lambda r: int(r["iteration"])):
        if float(row["success_rate"]) >= target:
            return int(row["demos_added"])
    return None

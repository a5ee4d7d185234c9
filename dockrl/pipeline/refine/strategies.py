"""Where each arm of the refinement loop asks for its next demonstrations.

Three strategies (``dockrl refine --strategy`` / ``--arms``):

- ``takeover``: for failed evaluation episodes of the arm's own policy the
  operator takes over *where the policy went wrong* (as in HG-DAgger): at
  the first state the policy had not learnt (all action values equal, so it
  acted at random), else ``back`` steps before the failure, and demonstrates
  from that exact pose to the goal.
- ``failed-starts``: new starts in the densest cells of a coarse grid over
  the failed episodes' start poses (:mod:`dockrl.pipeline.refine.failure_regions`).
- ``random``: starts drawn uniformly over the workspace (the control arm).

Each plan is a list of :class:`Request` (the pose the operator starts from,
its workspace coordinates, and the provenance written to ``meta/dockrl.json``).

>>> import numpy as np
>>> p = EpisodePath(np.arange(12.0).reshape(4, 3), np.zeros((4, 3)), ("F",) * 3,
...     (False, False, True, False))
>>> takeover_step(p, 3), takeover_step(EpisodePath(p.poses, p.perceived, p.actions,
...     (False,) * 4), 1)
((2, 'unlearnt'), (2, 'before-failure'))
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.errors import PipelineError
from dockrl.pipeline.refine.failure_regions import Workspace, target_starts
from dockrl.pipeline.refine.outcomes import EpisodeOutcomes, EpisodePath

FloatArray = NDArray[np.float64]
TAKEOVER, FAILED_STARTS, RANDOM = "takeover", "failed-starts", "random"
STRATEGIES = (TAKEOVER, FAILED_STARTS, RANDOM)

#: workspace coordinates (n, d) -> env poses (n, p), and back
PoseMap = Callable[[FloatArray], FloatArray]


def identity(values: FloatArray) -> FloatArray:
    """The pose map of a workspace whose coordinates are the poses."""
    return np.asarray(values, dtype=np.float64)


@dataclass(frozen=True)
class Request:
    """One demonstration asked for: the operator starts at ``pose``.

    ``start``: the pose in workspace coordinates (for the plots);
    ``provenance``: ``strategy`` and, for take-over, the evaluation
    ``episode`` and ``step`` it came from, ``reason`` (``unlearnt`` |
    ``before-failure``), the ``perceived_state`` there and the episode's
    ``outcome`` and ``failure_step``.
    """

    pose: tuple[float, ...]
    start: tuple[float, ...]
    provenance: dict[str, Any] = field(default_factory=dict)

    @property
    def strategy(self) -> str:
        """The strategy that asked for it."""
        return str(self.provenance.get("strategy", ""))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (``from_dict`` inverts it)."""
        return {"pose": list(self.pose), "start": list(self.start), "provenance": self.provenance}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Request:
        """Inverse of :meth:`to_dict`."""
        return cls(
            tuple(float(v) for v in d["pose"]),
            tuple(float(v) for v in d["start"]),
            dict(d.get("provenance") or {}),
        )


def check_strategies(arms: Sequence[str], where: str = "refine: arms") -> tuple[str, ...]:
    """``arms`` as a tuple of known, distinct strategies; PipelineError otherwise."""
    out = tuple(str(a) for a in arms)
    if not out:
        msg = f"{where}: need at least one of {list(STRATEGIES)}"
        raise PipelineError(msg)
    unknown = [a for a in out if a not in STRATEGIES]
    if unknown:
        msg = f"{where}: {unknown[0]}: unknown strategy (known: {', '.join(STRATEGIES)})"
        raise PipelineError(msg)
    if len(set(out)) != len(out):
        msg = f"{where}: {','.join(out)}: an arm is listed twice"
        raise PipelineError(msg)
    return out


def failure_step(path: EpisodePath) -> int:
    """Where a failed episode failed: the state it ended in, or -- when it ended
    after losing sight of the landmarks -- the state where it lost them for the
    last time (the steps after it are drift the policy cannot correct, e.g. a
    sidestep repeated until it leaves the workspace).

    >>> import numpy as np
    >>> z = np.zeros((5, 1))
    >>> failure_step(EpisodePath(z, z, ("F",) * 4, (False,) * 5, (False, False, True, True, True)))
    2
    >>> failure_step(EpisodePath(z, z, ("F",) * 4, (False,) * 5))
    4
    """
    end = path.steps
    if not path.lost or not path.lost[end]:
        return end
    t = end
    while t > 0 and path.lost[t - 1]:
        t -= 1
    return t


def takeover_step(path: EpisodePath, back: int) -> tuple[int, str]:
    """``(step, reason)`` where the operator takes over a failed episode.

    The first state the policy had not learnt (``reason="unlearnt"``), else
    ``back`` steps before the failure (:func:`failure_step`;
    ``"before-failure"``, at least 0). The state the episode ended in is
    never a take-over point.
    """
    for t, flag in enumerate(path.unlearnt[: path.steps]):
        if flag:
            return t, "unlearnt"
    return max(0, min(failure_step(path), path.steps) - back), "before-failure"


@dataclass(frozen=True)
class PlanContext:
    """What a strategy may use besides the evaluation: the workspace, its failure
    grid, a seeded generator, the take-over offset and the pose maps."""

    workspace: Workspace
    cells: tuple[int, ...]
    rng: np.random.Generator
    back: int = 3
    to_pose: PoseMap = identity
    to_start: PoseMap = identity
    #: keep the episode's actions and states up to the take-over step in the
    #: provenance (``prefix_actions`` / ``prefix_states``: a generic env reaches
    #: the take-over point by replaying them, :mod:`dockrl.pipeline.refine.task`)
    prefix: bool = False


def _takeover(n: int, ev: EpisodeOutcomes, ctx: PlanContext) -> list[Request]:
    failed = [i for i in ev.failed() if i in ev.paths]
    if ev.failed() and not failed:
        msg = "takeover: the evaluation kept no trajectories of the failed episodes"
        raise PipelineError(msg)
    picks = sorted(ctx.rng.choice(len(failed), size=min(n, len(failed)), replace=False).tolist())
    out = []
    for j in picks:
        i = failed[j]
        path = ev.paths[i]
        t, reason = takeover_step(path, ctx.back)
        pose = path.poses[t]
        provenance = {
            "strategy": TAKEOVER,
            "episode": i,
            "step": t,
            "reason": reason,
            "pose": pose.tolist(),
            "perceived_state": [None if np.isnan(v) else float(v) for v in path.perceived[t]],
            "outcome": ev.outcomes[i],
            "failure_step": failure_step(path),
            "steps": path.steps,
        }
        if ctx.prefix:
            provenance["prefix_actions"] = list(path.actions[:t])
            provenance["prefix_states"] = [_nan_free(row) for row in path.perceived[: t + 1]]
        start = ctx.to_start(pose.reshape(1, -1))[0]
        out.append(Request(tuple(pose.tolist()), tuple(start.tolist()), provenance))
    return out


def _nan_free(row: FloatArray) -> list[float | None]:
    return [None if np.isnan(v) else float(v) for v in row]


def _from_starts(strategy: str, starts: FloatArray, ctx: PlanContext) -> list[Request]:
    poses = ctx.to_pose(starts)
    return [
        Request(tuple(p.tolist()), tuple(s.tolist()), {"strategy": strategy})
        for p, s in zip(poses, starts, strict=True)
    ]


def _failed_starts(n: int, ev: EpisodeOutcomes, ctx: PlanContext) -> list[Request]:
    starts = target_starts(ev.failed_starts(), n, ctx.workspace, ctx.cells, ctx.rng)
    return _from_starts(FAILED_STARTS, starts, ctx)


def _random(n: int, ev: EpisodeOutcomes, ctx: PlanContext) -> list[Request]:
    return _from_starts(RANDOM, ctx.workspace.sample_uniform(n, ctx.rng), ctx)


#: strategy -> planner(n, evaluation of the arm's policy, context)
PLANNERS: dict[str, Callable[[int, EpisodeOutcomes, PlanContext], list[Request]]] = {
    TAKEOVER: _takeover,
    FAILED_STARTS: _failed_starts,
    RANDOM: _random,
}


def plan_requests(strategy: str, n: int, ev: EpisodeOutcomes, ctx: PlanContext) -> list[Request]:
    """Up to ``n`` requests of ``strategy`` after evaluation ``ev`` of the arm's policy.

    ``takeover`` gives fewer when fewer episodes failed (one per failed
    episode, drawn without replacement); the others always ``n``.
    """
    planner = PLANNERS.get(strategy)
    if planner is None:
        msg = f"refine: strategy: {strategy}: unknown (known: {', '.join(STRATEGIES)})"
        raise PipelineError(msg)
    return planner(n, ev, ctx)

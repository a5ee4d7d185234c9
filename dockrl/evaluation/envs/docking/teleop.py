"""The simulated tele-operator: an expert steering on the true pose, with operator noise.

A human watching the robot sees where it really is (the paper's ceiling
camera), not what it perceives. :class:`ExpertOperator` therefore plans on
the *true* pose: among the six actions it picks the one whose nominal
(noise-free) result is closest to the goal pose in the goal's frame,

    J(pose) = |e|_1 + 0.25 |e|_2,   e = (dx / 2.5 cm, dy / 2.5 cm, dyaw / 9°),

never one that would come closer than ``safety_margin`` to the station,
leave the workspace or lose the small markers from the camera's view;
ties go to the order in ``preference`` (forward docking prefers walking and
turning over the unreliable sidesteps; backward docking uses sidesteps as
its main actions, as in the paper). With probability ``suboptimal_prob``
the operator instead presses another admissible key (operator noise).

By default a demonstration ends when the robot's own perceived goal test
fires, as it will when the learnt policy acts (the operator keeps steering
until then; the env judges success or false positive from the true pose);
``end_on="operator"`` ends it as soon as the true pose is docked instead.

>>> from dockrl.evaluation.envs.docking.scenario import FORWARD
>>> op = ExpertOperator(FORWARD, noise=OperatorNoise(0.0))
>>> ACTIONS[op.best_action((0.40, 0.0, math.pi))]
'F'
>>> ACTIONS[op.best_action((0.40, 0.0, math.pi - 0.3))]
'TL'
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.perception import centred_pan
from dockrl.evaluation.envs.docking.robot import (
    ACTIONS,
    NOMINAL,
    STEP_M,
    TURN_RAD,
    Pose,
    body_move,
    wrap_angle,
)
from dockrl.evaluation.envs.docking.scenario import LEFT_ID, RIGHT_ID, Scenario
from dockrl.evaluation.envs.outcome import episode_outcome

#: Weight of the Euclidean term of the goal cost: among equally good moves it
#: prefers reducing the largest error first (e.g. correcting a lateral offset
#: early, while the markers are still in view, rather than at the end).
L2_WEIGHT = 0.25

#: Default key preferences (earlier wins ties) per scenario name.
PREFERENCES: dict[str, tuple[str, ...]] = {
    "forward": ("F", "TL", "TR", "B", "L", "R"),
    "backward": ("L", "R", "F", "B", "TL", "TR"),
}


@dataclass(frozen=True)
class OperatorNoise:
    """How often the operator presses a suboptimal (but admissible) key."""

    suboptimal_prob: float = 0.1

    def __post_init__(self) -> None:
        p = self.suboptimal_prob
        if not (isinstance(p, int | float) and math.isfinite(p) and 0.0 <= p <= 1.0):
            msg = f"OperatorNoise: suboptimal_prob: must be in [0, 1], got {p!r}"
            raise EvaluationError(msg)


def goal_cost(scenario: Scenario, pose: Pose) -> float:
    """Steps-normalised L1 distance of ``pose`` from the goal, in the goal's frame.

    >>> from dockrl.evaluation.envs.docking.scenario import FORWARD
    >>> goal_cost(FORWARD, FORWARD.goal_pose)
    0.0
    >>> round(goal_cost(FORWARD, (0.20, 0.0, math.pi)), 3)
    2.5
    """
    gx, gy, gyaw = scenario.goal_pose
    dxw, dyw = pose[0] - gx, pose[1] - gy
    c, s = math.cos(gyaw), math.sin(gyaw)
    ex, ey = c * dxw + s * dyw, -s * dxw + c * dyw
    e = np.array([ex / STEP_M, ey / STEP_M, wrap_angle(pose[2] - gyaw) / TURN_RAD])
    return float(np.abs(e).sum() + L2_WEIGHT * np.sqrt(e @ e))


@dataclass
class ExpertOperator:
    """Greedy expert on the true pose (see the module docstring)."""

    scenario: Scenario
    noise: OperatorNoise = field(default_factory=OperatorNoise)
    preference: Sequence[str] | None = None
    #: Clearance (m) the operator keeps from the station beyond the robot's radius.
    safety_margin: float = 0.005
    #: Horizontal field of view (rad) of the head camera; the operator keeps
    #: both small markers inside it, ``view_margin`` (rad) from the edge.
    hfov: float = field(default_factory=lambda: CameraModel().hfov)
    view_margin: float = math.radians(4.0)

    def __post_init__(self) -> None:
        pref = tuple(self.preference or PREFERENCES.get(self.scenario.name, ACTIONS))
        if sorted(pref) != sorted(ACTIONS):
            msg = f"ExpertOperator: preference: must order all of {list(ACTIONS)}, got {list(pref)}"
            raise EvaluationError(msg)
        self._order = [ACTIONS.index(a) for a in pref]

    def safe(self, pose: Pose) -> bool:
        """Clear of the station by the margin and inside the workspace."""
        clear = not self.scenario.collides(pose, self.safety_margin)
        return clear and self.scenario.in_workspace(pose)

    def markers_in_view(self, pose: Pose) -> bool:
        """Both small markers inside the camera's view (the head tracks in backward docking)."""
        pan = 0.0
        if self.scenario.head_tracking:
            pan = centred_pan(pose, self.scenario.markers)
        half = self.hfov / 2.0 - self.view_margin
        for m in self.scenario.markers:
            if m.marker_id not in (LEFT_ID, RIGHT_ID):
                continue
            bearing = wrap_angle(math.atan2(m.y - pose[1], -pose[0]) - pose[2] - pan)
            if abs(bearing) > half or pose[0] <= 0.0:
                return False
        return True

    def admissible(self, pose: Pose) -> list[int]:
        """Actions whose nominal result is safe and keeps the markers in view
        (if none is, the safe ones; if none is safe, all)."""
        nxt = {a: body_move(pose, *NOMINAL[ACTIONS[a]]) for a in self._order}
        safe = [a for a in self._order if self.safe(nxt[a])]
        seen = [a for a in safe if self.markers_in_view(nxt[a])]
        return seen or safe or list(self._order)

    def best_action(self, pose: Pose) -> int:
        """The admissible action with the lowest nominal goal cost (ties: preference)."""
        candidates = self.admissible(pose)
        costs = [
            goal_cost(self.scenario, body_move(pose, *NOMINAL[ACTIONS[a]])) for a in candidates
        ]
        best = min(range(len(candidates)), key=lambda i: (round(costs[i], 9), i))
        return candidates[best]

    def act(self, pose: Pose, rng: np.random.Generator) -> tuple[int, bool]:
        """``(action, suboptimal)``: the best action, or with the noise rate another one."""
        best = self.best_action(pose)
        if self.noise.suboptimal_prob > 0 and rng.random() < self.noise.suboptimal_prob:
            others = [a for a in self.admissible(pose) if a != best]
            if others:
                return int(others[int(rng.integers(len(others)))]), True
        return best, False


@dataclass
class TeleopEpisode:
    """What one tele-operated episode produced (before any file is written)."""

    start: Pose
    outcome: str
    abort_reason: str | None
    states: list[NDArray[np.float64]] = field(default_factory=list)
    actions: list[str] = field(default_factory=list)
    true_poses: list[Pose] = field(default_factory=list)
    images: list[NDArray[np.uint8]] = field(default_factory=list)
    suboptimal: int = 0

    @property
    def steps(self) -> int:
        return len(self.actions)

    @property
    def success(self) -> bool:
        return self.outcome == "success"


#: How a tele-operated episode ends (see :func:`teleoperate`).
END_MODES = ("perception", "operator")


def never_goal(state: Any) -> bool:
    """Goal test that never fires: the operator, not the perception, ends a demo."""
    return False


def teleoperate(
    env: Any,
    operator: ExpertOperator,
    *,
    seed: int | None,
    start: Pose | None = None,
    max_steps: int = 80,
    state_fn: Any = None,
    end_on: str = "perception",
) -> TeleopEpisode:
    """Drive the docking ``env`` with ``operator``.

    Frame *t* holds the state perceived before action *t*, the action and the
    true pose then. ``end_on="perception"``: the episode ends when the
    robot's own goal test fires (as it will when the policy acts), with the
    env's outcome -- ``success`` when the true pose is docked, else
    ``false_positive``; the operator keeps steering on the true pose until
    then. ``end_on="operator"``: it ends ``success`` as soon as the true pose
    is within the goal tolerance (give the env the goal test
    :func:`never_goal`). Either way ``aborted`` when the env aborts
    (collision, workspace, markers lost) or after ``max_steps``.
    ``state_fn`` maps an observation to the logged state.
    """
    if end_on not in END_MODES:
        msg = f"teleoperate: end_on: expected one of {END_MODES}, got {end_on!r}"
        raise EvaluationError(msg)
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
    options = {"pose": list(start)} if start is not None else None
    obs, info = env.reset(seed=seed, options=options)
    pose: Pose = tuple(float(v) for v in info["true_pose"])  # type: ignore[assignment]
    episode = TeleopEpisode(start=pose, outcome="aborted", abort_reason="max_steps")
    scenario = operator.scenario
    for _ in range(max_steps):
        state = np.asarray(state_fn(obs) if state_fn else obs, dtype=np.float64)
        action, worse = operator.act(pose, rng)
        episode.states.append(state)
        episode.actions.append(ACTIONS[action])
        episode.true_poses.append(pose)
        image = info.get("image")
        if image is not None:
            episode.images.append(np.asarray(image, dtype=np.uint8))
        episode.suboptimal += int(worse)
        obs, _r, terminated, truncated, info = env.step(action)
        pose = tuple(float(v) for v in info["true_pose"])  # type: ignore[assignment]
        if terminated or truncated:
            episode.outcome, episode.abort_reason = episode_outcome(terminated, truncated, info)
            if end_on == "operator" and episode.outcome != "aborted":
                episode.outcome, episode.abort_reason = "aborted", "env_terminated"
            break
        if end_on == "operator" and scenario.at_goal(pose):
            episode.outcome, episode.abort_reason = "success", None
            break
    episode.true_poses.append(pose)
    return episode

"""Kinematic mobile base: the paper's discrete actions and their actuation noise.

A pose is ``(x, y, yaw)`` in metres / radians in the world frame (yaw 0
faces +x, counter-clockwise positive). The robot's *left* is the heading
rotated by +90°. Pure numpy: the analytic simulator never needs pybullet.

The noise model follows the paper's Sections 5.1 and 6: every move gets a
small Gaussian error, and turns and sidesteps are "very unreliable" -- with
configurable rates sidesteps (``L``/``R``) stand still, turn slightly
instead, or step to the opposite side, and turns (``TL``/``TR``) stand
still, turn only part of the step, or turn the opposite way.

>>> p = apply_action((0.0, 0.0, 0.0), ACTIONS.index("F"), noise=NO_NOISE)
>>> [round(v, 4) for v in p]
[0.025, 0.0, 0.0]
>>> p = apply_action((0.0, 0.0, 0.0), ACTIONS.index("L"), noise=NO_NOISE)
>>> [round(v, 4) for v in p]
[0.0, 0.025, 0.0]
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from dockrl.errors import EvaluationError
from dockrl.io.table import check_keys

#: Action names in index order (the ``action`` feature's ``names``).
ACTIONS: tuple[str, ...] = ("F", "B", "L", "R", "TL", "TR")

#: Nominal step sizes (the paper's Section 5.1).
STEP_M = 0.025
TURN_RAD = math.radians(9.0)

#: action name -> (forward m, left m, turn rad) nominal displacement in the body frame.
NOMINAL: dict[str, tuple[float, float, float]] = {
    "F": (STEP_M, 0.0, 0.0),
    "B": (-STEP_M, 0.0, 0.0),
    "L": (0.0, STEP_M, 0.0),
    "R": (0.0, -STEP_M, 0.0),
    "TL": (0.0, 0.0, TURN_RAD),
    "TR": (0.0, 0.0, -TURN_RAD),
}

Pose = tuple[float, float, float]


@dataclass(frozen=True)
class ActuationNoise:
    """Actuation noise rates and magnitudes (all zero = a perfect robot).

    ``trans_frac``: σ of the translation error as a fraction of the step;
    ``drift_m``: σ of the perpendicular drift of every move (m);
    ``yaw_rad``: σ of the heading error of every move (rad);
    ``turn_frac``: σ of the turn error as a fraction of 9°;
    ``side_stand``, ``side_turn``, ``side_opposite``: probabilities that a
    sidestep stands still, turns by ``side_turn_rad`` (random sign) instead
    of stepping, or steps to the opposite side;
    ``turn_stand``, ``turn_partial``, ``turn_opposite``: probabilities that a
    turn stands still, turns only a uniform 0-50 % of the step, or turns the
    opposite way. The paper calls "the turn and sideward movements ... very
    unreliable" in one breath (Section 5.1) and details the failures only for
    the sidesteps (Section 6: "stand-still, slight turns or even side
    movements to the opposite direction"), so turns get the sidesteps' rates.
    """

    trans_frac: float = 0.10
    drift_m: float = 0.002
    yaw_rad: float = math.radians(1.0)
    turn_frac: float = 0.15
    side_stand: float = 0.15
    side_turn: float = 0.10
    side_opposite: float = 0.05
    side_turn_rad: float = math.radians(4.0)
    turn_stand: float = 0.15
    turn_partial: float = 0.10
    turn_opposite: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value) or value < 0:
                msg = f"ActuationNoise: {f.name}: must be a finite number >= 0, got {value!r}"
                raise EvaluationError(msg)
        if self.side_stand + self.side_turn + self.side_opposite > 1.0:
            msg = (
                "ActuationNoise: side_stand + side_turn + side_opposite: must be <= 1, got "
                f"{self.side_stand + self.side_turn + self.side_opposite}"
            )
            raise EvaluationError(msg)
        if self.turn_stand + self.turn_partial + self.turn_opposite > 1.0:
            msg = (
                "ActuationNoise: turn_stand + turn_partial + turn_opposite: must be <= 1, got "
                f"{self.turn_stand + self.turn_partial + self.turn_opposite}"
            )
            raise EvaluationError(msg)

    def to_dict(self) -> dict[str, float]:
        """Plain dict (for info / metadata)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ActuationNoise:
        """Build from a dict; unknown keys raise :class:`EvaluationError`."""
        check_keys(data, {f.name for f in fields(cls)}, "ActuationNoise", "", EvaluationError)
        return cls(**{k: float(v) for k, v in data.items()})


#: A perfect robot.
NO_NOISE = ActuationNoise(**dict.fromkeys(ActuationNoise.__dataclass_fields__, 0.0))


def wrap_angle(a: float) -> float:
    """Wrap an angle to [-pi, pi).

    >>> round(wrap_angle(3 * math.pi / 2), 6)
    -1.570796
    """
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def action_index(action: int | str) -> int:
    """Index of an action given by index or name; bad ones raise :class:`EvaluationError`.

    >>> action_index("TR"), action_index(1)
    (5, 1)
    """
    if isinstance(action, str):
        if action not in ACTIONS:
            msg = f"action: unknown action name {action!r} (known: {list(ACTIONS)})"
            raise EvaluationError(msg)
        return ACTIONS.index(action)
    try:
        idx = int(action)
    except (TypeError, ValueError) as err:
        msg = f"action: not an action index: {action!r}"
        raise EvaluationError(msg) from err
    if idx != action or not 0 <= idx < len(ACTIONS):
        msg = f"action: index must be an integer in [0, {len(ACTIONS)}), got {action!r}"
        raise EvaluationError(msg)
    return idx


def body_move(pose: Pose, forward: float, left: float, turn: float) -> Pose:
    """Move by a body-frame displacement, then turn (exact, no noise).

    >>> [round(v, 4) for v in body_move((1.0, 0.0, math.pi / 2), 0.1, 0.0, 0.0)]
    [1.0, 0.1, 1.5708]
    """
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    return (x + c * forward - s * left, y + s * forward + c * left, wrap_angle(yaw + turn))


def noisy_displacement(
    name: str, noise: ActuationNoise, rng: np.random.Generator | None
) -> tuple[tuple[float, float, float], str]:
    """Sample the executed body-frame displacement of action ``name``.

    Returns ``((forward, left, turn), mode)`` where mode is ``"nominal"``,
    ``"stand"``, ``"turn"`` or ``"opposite"`` (the sidestep failure modes) or
    ``"partial"`` (a turn that turned only part of the step).
    """
    fwd, left, turn = NOMINAL[name]
    mode = "nominal"
    if rng is None:
        return (fwd, left, turn), mode
    if name in ("L", "R"):
        u = float(rng.random())
        if u < noise.side_stand:
            mode, left = "stand", 0.0
        elif u < noise.side_stand + noise.side_turn:
            mode = "turn"
            turn = noise.side_turn_rad * (1.0 if rng.random() < 0.5 else -1.0)
            left *= float(rng.uniform(0.0, 0.5))
        elif u < noise.side_stand + noise.side_turn + noise.side_opposite:
            mode, left = "opposite", -left
    elif name in ("TL", "TR"):
        u = float(rng.random())
        if u < noise.turn_stand:
            mode, turn = "stand", 0.0
        elif u < noise.turn_stand + noise.turn_partial:
            mode, turn = "partial", turn * float(rng.uniform(0.0, 0.5))
        elif u < noise.turn_stand + noise.turn_partial + noise.turn_opposite:
            mode, turn = "opposite", -turn
    step = math.hypot(fwd, left)
    if step > 0:
        scale = 1.0 + noise.trans_frac * float(rng.standard_normal())
        fwd, left = fwd * scale, left * scale
    # perpendicular drift and heading error on every move
    if fwd != 0.0:
        left += noise.drift_m * float(rng.standard_normal())
    else:
        fwd += noise.drift_m * float(rng.standard_normal())
    turn += noise.yaw_rad * float(rng.standard_normal())
    if name in ("TL", "TR") and mode != "stand":
        turn += noise.turn_frac * TURN_RAD * float(rng.standard_normal())
    return (fwd, left, turn), mode


def apply_action(
    pose: Pose,
    action: int | str,
    *,
    noise: ActuationNoise = NO_NOISE,
    rng: np.random.Generator | None = None,
) -> Pose:
    """The pose after executing ``action`` (index or name) from ``pose``.

    Without ``rng`` the move is nominal (noise-free) whatever ``noise`` says.
    """
    name = ACTIONS[action_index(action)]
    (fwd, left, turn), _ = noisy_displacement(name, noise, rng)
    return body_move(pose, fwd, left, turn)

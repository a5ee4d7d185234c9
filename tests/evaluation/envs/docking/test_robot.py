"""Tests of dockrl.evaluation.envs.docking.robot: actions, pose math, actuation noise."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.robot import (
    ACTIONS,
    NO_NOISE,
    STEP_M,
    TURN_RAD,
    ActuationNoise,
    action_index,
    apply_action,
    noisy_displacement,
    wrap_angle,
)


def test_action_order_is_the_contract() -> None:
    assert ACTIONS == ("F", "B", "L", "R", "TL", "TR")


@pytest.mark.parametrize(
    ("action", "expected"),
    [
        ("F", (STEP_M * math.cos(1.0), STEP_M * math.sin(1.0), 1.0)),
        ("B", (-STEP_M * math.cos(1.0), -STEP_M * math.sin(1.0), 1.0)),
        ("L", (-STEP_M * math.sin(1.0), STEP_M * math.cos(1.0), 1.0)),
        ("R", (STEP_M * math.sin(1.0), -STEP_M * math.cos(1.0), 1.0)),
        ("TL", (0.0, 0.0, 1.0 + TURN_RAD)),
        ("TR", (0.0, 0.0, 1.0 - TURN_RAD)),
    ],
)
def test_nominal_moves_in_body_frame(action: str, expected: tuple[float, float, float]) -> None:
    got = apply_action((0.0, 0.0, 1.0), action, noise=NO_NOISE)
    assert got == pytest.approx(expected, abs=1e-12)


def test_opposite_moves_cancel() -> None:
    p = (0.3, -0.2, 2.5)
    for a, b in (("F", "B"), ("L", "R"), ("TL", "TR")):
        assert apply_action(apply_action(p, a), b) == pytest.approx(p, abs=1e-12)


def test_wrap_angle_range() -> None:
    for a in np.linspace(-20, 20, 101):
        w = wrap_angle(float(a))
        assert -math.pi <= w < math.pi
        assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)


def test_sidestep_failure_rates_follow_the_config() -> None:
    noise = ActuationNoise(side_stand=0.3, side_turn=0.2, side_opposite=0.1)
    rng = np.random.default_rng(0)
    modes = Counter(noisy_displacement("L", noise, rng)[1] for _ in range(4000))
    assert modes["stand"] / 4000 == pytest.approx(0.3, abs=0.03)
    assert modes["turn"] / 4000 == pytest.approx(0.2, abs=0.03)
    assert modes["opposite"] / 4000 == pytest.approx(0.1, abs=0.02)
    # forward moves never fail that way
    assert {noisy_displacement("F", noise, rng)[1] for _ in range(200)} == {"nominal"}


def test_turn_failure_rates_follow_the_config() -> None:
    noise = ActuationNoise(
        turn_stand=0.3, turn_partial=0.2, turn_opposite=0.1, yaw_rad=0.0, turn_frac=0.0
    )
    rng = np.random.default_rng(0)
    draws = [noisy_displacement("TL", noise, rng) for _ in range(4000)]
    modes = Counter(m for _, m in draws)
    assert modes["stand"] / 4000 == pytest.approx(0.3, abs=0.03)
    assert modes["partial"] / 4000 == pytest.approx(0.2, abs=0.03)
    assert modes["opposite"] / 4000 == pytest.approx(0.1, abs=0.02)
    turns = {m: [d[2] for d, mm in draws if mm == m] for m in modes}
    assert all(t == 0.0 for t in turns["stand"])  # stand-still: no rotation at all
    assert all(0.0 <= t <= 0.5 * TURN_RAD for t in turns["partial"])
    assert np.mean(turns["partial"]) == pytest.approx(0.25 * TURN_RAD, rel=0.1)
    assert turns["opposite"] == pytest.approx([-TURN_RAD] * len(turns["opposite"]))
    assert turns["nominal"] == pytest.approx([TURN_RAD] * len(turns["nominal"]))
    # the defaults are the sidesteps' rates (the paper: both "very unreliable")
    d = ActuationNoise()
    assert (d.turn_stand, d.turn_partial, d.turn_opposite) == (
        d.side_stand,
        d.side_turn,
        d.side_opposite,
    )
    assert NO_NOISE.turn_stand == NO_NOISE.turn_partial == NO_NOISE.turn_opposite == 0.0


def test_opposite_sidestep_goes_the_other_way() -> None:
    noise = ActuationNoise(side_stand=0.0, side_turn=0.0, side_opposite=1.0, trans_frac=0.0)
    (_, left, _), mode = noisy_displacement("L", noise, np.random.default_rng(1))
    assert mode == "opposite" and left == pytest.approx(-STEP_M, abs=0.01)


def test_gaussian_noise_spread_of_forward_steps() -> None:
    noise = ActuationNoise(trans_frac=0.1, drift_m=0.002, yaw_rad=0.01)
    rng = np.random.default_rng(2)
    d = np.array([noisy_displacement("F", noise, rng)[0] for _ in range(3000)])
    assert d[:, 0].mean() == pytest.approx(STEP_M, rel=0.02)
    assert d[:, 0].std() == pytest.approx(0.1 * STEP_M, rel=0.1)
    assert d[:, 1].std() == pytest.approx(0.002, rel=0.1)
    assert d[:, 2].std() == pytest.approx(0.01, rel=0.1)


def test_same_seed_same_moves() -> None:
    noise = ActuationNoise()
    a = [apply_action((0, 0, 0), "L", noise=noise, rng=np.random.default_rng(5)) for _ in range(2)]
    assert a[0] == a[1]


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        ("X", "unknown action name"),
        (6, "index must be"),
        (1.5, "index must be"),
        (None, "not an action index"),
    ],
)
def test_bad_actions_raise(bad: object, match: str) -> None:
    with pytest.raises(EvaluationError, match=match):
        action_index(bad)  # type: ignore[arg-type]


def test_bad_noise_raises() -> None:
    with pytest.raises(EvaluationError, match="side_stand: must be a finite number"):
        ActuationNoise(side_stand=-0.1)
    with pytest.raises(EvaluationError, match="must be <= 1"):
        ActuationNoise(side_stand=0.6, side_turn=0.3, side_opposite=0.2)
    with pytest.raises(EvaluationError, match="turn_stand \\+ turn_partial"):
        ActuationNoise(turn_stand=0.6, turn_partial=0.3, turn_opposite=0.2)
    with pytest.raises(EvaluationError, match=r"ActuationNoise: bogus: unknown key \(allowed: \["):
        ActuationNoise.from_dict({"bogus": 1.0})
    assert ActuationNoise.from_dict({"side_stand": 0.5}).side_stand == 0.5

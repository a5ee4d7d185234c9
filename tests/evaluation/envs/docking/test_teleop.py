"""Tests of the simulated tele-operator (expert on the true pose)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.envs import DockBackwardEnv, DockForwardEnv
from dockrl.evaluation.envs.docking.robot import ACTIONS, NO_NOISE, apply_action
from dockrl.evaluation.envs.docking.scenario import BACKWARD, FORWARD, StationGeometry
from dockrl.evaluation.envs.docking.teleop import (
    ExpertOperator,
    OperatorNoise,
    goal_cost,
    never_goal,
    teleoperate,
)


def _drive_nominal(op: ExpertOperator, pose: tuple[float, float, float], n: int = 60) -> int:
    """Steps the noise-free expert needs from ``pose``; -1 if it never docks."""
    for step in range(1, n + 1):
        pose = apply_action(pose, op.best_action(pose), noise=NO_NOISE)
        assert not op.scenario.collides(pose)
        if op.scenario.at_goal(pose):
            return step
    return -1


@pytest.mark.parametrize("scenario", [FORWARD, BACKWARD])
def test_noise_free_expert_docks_from_sampled_starts(scenario: object) -> None:
    op = ExpertOperator(scenario, noise=OperatorNoise(0.0))  # type: ignore[arg-type]
    rng = np.random.default_rng(0)
    for _ in range(100):
        start = scenario.sample_start(rng)  # type: ignore[attr-defined]
        assert _drive_nominal(op, start) > 0


def test_expert_turns_toward_goal_heading_and_steps_sideways() -> None:
    op = ExpertOperator(FORWARD, noise=OperatorNoise(0.0))
    assert ACTIONS[op.best_action((0.40, 0.0, math.pi + 0.3))] == "TR"
    # at the goal depth, 2 cm to the side: sidestep (facing -x, the robot's right is +y)
    assert ACTIONS[op.best_action((0.15, -0.02, math.pi))] == "R"
    assert ACTIONS[op.best_action((0.15, 0.02, math.pi))] == "L"
    # 7 cm to the side a sidestep would lose the right marker: turn toward it first
    assert ACTIONS[op.best_action((0.15, -0.07, math.pi))] == "TR"


def test_expert_never_picks_a_move_into_the_charger() -> None:
    op = ExpertOperator(BACKWARD, noise=OperatorNoise(0.0))
    # backward: robot faces +y, the charger block is behind it (y < -0.085);
    # stepping left (toward the panel, -x) here would bring it within the margin
    pose = (0.30, -0.02, math.pi / 2)
    a = ACTIONS[op.best_action(pose)]
    assert a != "L"
    nxt = apply_action(pose, a, noise=NO_NOISE)
    assert op.safe(nxt)


def test_markers_in_view() -> None:
    op = ExpertOperator(FORWARD, noise=OperatorNoise(0.0))
    assert op.markers_in_view((0.4, 0.0, math.pi))
    assert not op.markers_in_view((0.16, 0.08, math.pi))  # too close and too far to the side
    assert not op.markers_in_view((0.4, 0.0, 0.0))  # facing away


def test_goal_cost_zero_at_goal_and_symmetric() -> None:
    assert goal_cost(BACKWARD, BACKWARD.goal_pose) == 0.0
    a = goal_cost(FORWARD, (0.15, 0.02, math.pi))
    b = goal_cost(FORWARD, (0.15, -0.02, math.pi))
    assert a == pytest.approx(b) and a > 0


def test_operator_noise_rate() -> None:
    op = ExpertOperator(FORWARD, noise=OperatorNoise(0.3))
    rng = np.random.default_rng(1)
    flags = [op.act((0.40, 0.0, math.pi), rng)[1] for _ in range(2000)]
    assert 0.26 < np.mean(flags) < 0.34
    quiet = ExpertOperator(FORWARD, noise=OperatorNoise(0.0))
    assert not any(quiet.act((0.40, 0.0, math.pi), rng)[1] for _ in range(100))


@pytest.mark.parametrize(("cls", "lo", "hi"), [(DockForwardEnv, 9, 20), (DockBackwardEnv, 13, 30)])
def test_teleoperated_episodes_succeed_with_paper_like_lengths(
    cls: type, lo: float, hi: float
) -> None:
    env = cls(goal_test=never_goal)
    op = ExpertOperator(env.scenario)
    eps = [teleoperate(env, op, seed=s, end_on="operator") for s in range(12)]
    ok = [e for e in eps if e.success]
    assert len(ok) >= 10
    assert lo <= np.mean([e.steps for e in ok]) <= hi
    for e in ok:
        assert len(e.states) == len(e.actions) == e.steps
        assert len(e.true_poses) == e.steps + 1
        assert env.scenario.at_goal(e.true_poses[-1])
        assert not env.scenario.at_goal(e.true_poses[-2])
        assert e.images == []


def test_teleoperate_is_deterministic_and_honours_start() -> None:
    env = DockForwardEnv(goal_test=never_goal)
    op = ExpertOperator(env.scenario)
    a = teleoperate(env, op, seed=3, start=(0.38, 0.02, math.pi), end_on="operator")
    b = teleoperate(env, op, seed=3, start=(0.38, 0.02, math.pi), end_on="operator")
    assert a.actions == b.actions and a.true_poses == b.true_poses
    assert a.start[:2] == pytest.approx((0.38, 0.02))
    assert abs(abs(a.start[2]) - math.pi) < 1e-9


def test_teleoperate_max_steps_aborts() -> None:
    env = DockForwardEnv(goal_test=never_goal)
    ep = teleoperate(env, ExpertOperator(env.scenario), seed=0, max_steps=2)
    assert (ep.outcome, ep.abort_reason, ep.steps) == ("aborted", "max_steps", 2)


def test_perception_end_uses_the_robots_goal_test() -> None:
    env = DockForwardEnv()
    op = ExpertOperator(env.scenario)
    eps = [teleoperate(env, op, seed=s) for s in range(10)]
    assert {e.outcome for e in eps} <= {"success", "false_positive", "aborted"}
    ok = [e for e in eps if e.success]
    assert len(ok) >= 6
    for e in ok:  # ended by the perceived goal, with the true pose docked
        assert env.scenario.at_goal(e.true_poses[-1])
    with pytest.raises(EvaluationError, match=r"teleoperate: end_on: expected one of"):
        teleoperate(env, op, seed=0, end_on="never")


def test_bad_operator_settings() -> None:
    with pytest.raises(
        EvaluationError, match=r"OperatorNoise: suboptimal_prob: must be in \[0, 1\]"
    ):
        OperatorNoise(1.5)
    with pytest.raises(EvaluationError, match=r"ExpertOperator: preference: must order all"):
        ExpertOperator(FORWARD, preference=["F", "B"])


def test_the_expert_keeps_its_own_station_in_view() -> None:
    far = StationGeometry(marker_offset_y=0.15)  # the pair 15 cm along the panel
    pose = (0.20, 0.0, math.pi)  # facing the default pair
    assert ExpertOperator(FORWARD).markers_in_view(pose)
    assert not ExpertOperator(FORWARD.with_geometry(far)).markers_in_view(pose)
    # backward: the head tracks the pair where it is (a 90 deg pan would miss it)
    assert ExpertOperator(BACKWARD.with_geometry(far)).markers_in_view(BACKWARD.goal_pose)

"""Tests of dockrl.evaluation.envs.docking.perception: state variables, goal tests, head."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dockrl.errors import EvaluationError, PerceptionError
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.perception import (
    HEAD_PAN_LIMIT,
    NO_PERCEPTION_NOISE,
    CellGoalTest,
    PerceptionNoise,
    apply_noise,
    backward_goal,
    backward_state,
    forward_goal,
    forward_state,
    marker_distance_cm,
    markers_bearing,
    read_pan,
    recentre_head,
    to_nan,
    tracked_bearing,
)


def _square(u: float, v: float, side: float) -> np.ndarray:
    return np.array([[u, v], [u + side, v], [u + side, v + side], [u, v + side]])


def test_marker_distance_uses_the_vertical_edges() -> None:
    # a marker squeezed horizontally (seen at an angle) keeps its distance
    wide = _square(0, 0, 20)
    narrow = wide.copy()
    narrow[1:3, 0] = 10
    assert marker_distance_cm(wide, 0.03, 200.0) == pytest.approx(30.0)
    assert marker_distance_cm(narrow, 0.03, 200.0) == pytest.approx(30.0)


def test_forward_state_from_detections() -> None:
    cam = CameraModel()
    f = cam.focal_px
    # left marker at 30 cm (height f*3/30 px), right at 20 cm; centred about u = cx - 10
    hl, hr = f * 3 / 30, f * 3 / 20
    det = {1: _square(cam.cx - 40, 100, hl), 2: _square(cam.cx + 20, 100, hr)}
    uc = 0.5 * ((cam.cx - 40 + hl / 2) + (cam.cx + 20 + hr / 2))
    d, phi, alpha = forward_state(det, cam)
    assert (d, phi) == pytest.approx((25.0, 10.0))
    assert alpha == pytest.approx(math.atan((cam.cx - uc) / f))
    assert forward_state({1: det[1]}, cam) is None


def test_backward_state_absent_is_nan() -> None:
    cam = CameraModel()
    det = {2: _square(100, 100, cam.focal_px * 3 / 25)}
    s = backward_state(det, cam, 1.5)
    assert math.isnan(s[0]) and s[1] == pytest.approx(25.0) and s[2] == 1.5


def test_bad_corners_raise() -> None:
    with pytest.raises(PerceptionError, match="corners: need a finite"):
        marker_distance_cm(np.zeros((3, 2)), 0.03, 200.0)
    with pytest.raises(PerceptionError, match="degenerate marker"):
        marker_distance_cm(np.zeros((4, 2)), 0.03, 200.0)


def test_goal_tests() -> None:
    assert forward_goal(np.array([15.0, 0.0, 0.0]))
    assert forward_goal(np.array([17.0, 0.0, 0.0]))  # d bin 0 is [15, 17.14) + clipped
    assert not forward_goal(np.array([17.5, 0.0, 0.0]))
    assert not forward_goal(np.array([15.0, 1.5, 0.0]))
    assert not forward_goal(np.array([15.0, 0.0, 0.1]))
    assert backward_goal(np.array([14.0, 14.0, math.radians(90)]))
    assert not backward_goal(np.array([14.0, 14.0, math.radians(100)]))
    assert not backward_goal(np.array([14.0, 18.0, math.radians(90)]))
    assert not backward_goal(np.array([np.nan, 14.0, math.radians(90)]))
    assert not backward_goal(np.array([-1.0, 14.0, math.radians(90)]))


def test_to_nan() -> None:
    out = to_nan(np.array([[-1.0, 3.0, -1.0], [2.0, -1.0, 0.5]]))
    assert np.isnan(out[0, 0]) and np.isnan(out[1, 1]) and out[0, 2] == -1.0


def test_apply_noise_drops_and_jitters() -> None:
    cam = CameraModel()
    det = {1: _square(10, 10, 20), 2: _square(50, 10, 20)}
    rng = np.random.default_rng(0)
    assert apply_noise(det, PerceptionNoise(corner_px=0, miss_prob=1.0), cam, rng) == {}
    same = apply_noise(det, NO_PERCEPTION_NOISE, cam, rng)
    assert all(np.array_equal(same[k], det[k]) for k in det)
    jit = [
        apply_noise(det, PerceptionNoise(corner_px=0.5, miss_prob=0), cam, rng)[1]
        for _ in range(500)
    ]
    assert (np.array(jit) - det[1]).std() == pytest.approx(0.5, rel=0.1)


def test_markers_bearing() -> None:
    pose = (0.3, 0.1, math.pi / 2)
    assert markers_bearing(pose) == pytest.approx(
        math.atan2(-0.1, -0.3) + 2 * math.pi - math.pi / 2
    )
    assert markers_bearing((0.3, 0.0, math.pi / 2)) == pytest.approx(math.pi / 2)


def test_head_tracker_recentres_on_what_it_detects() -> None:
    from dockrl.evaluation.envs.docking.analytic import AnalyticPerception

    cam = CameraModel()
    seen = AnalyticPerception(cam)
    pose = (0.3, 0.1, math.pi / 2)
    true = markers_bearing(pose)
    # a frame taken with the head 15° off the markers: one re-centring step
    pan = true - math.radians(15.0)
    det = seen.visible(pose, pan)
    assert {1, 2} <= set(det)
    new = recentre_head(pan, det, cam, NO_PERCEPTION_NOISE, None)
    assert new == pytest.approx(true, abs=math.radians(0.5))
    # only one small marker detected: the tracker follows that one
    one = {2: det[2]}
    assert tracked_bearing(one, cam) == pytest.approx(cam.bearing(float(np.mean(det[2][:, 0]))))
    # nothing detected: the head holds, whatever the pose
    assert tracked_bearing({0: det[0]} if 0 in det else {}, cam) is None
    assert recentre_head(pan, {}, cam, PerceptionNoise(), np.random.default_rng(0)) == pan
    # the joint limit saturates
    far = {1: det[1] + np.array([-150.0, 0.0]), 2: det[2] + np.array([-150.0, 0.0])}
    assert recentre_head(HEAD_PAN_LIMIT - 0.01, far, cam, NO_PERCEPTION_NOISE, None) == (
        HEAD_PAN_LIMIT
    )


def test_head_tracker_and_encoder_noise() -> None:
    cam = CameraModel()
    centred = {1: _square(150, 110, 10), 2: _square(160, 110, 10)}  # midpoint u = 160
    rng = np.random.default_rng(1)
    noise = PerceptionNoise(pan_track_deg=2.0, pan_encoder_deg=1.0)
    base = recentre_head(1.5, centred, cam, NO_PERCEPTION_NOISE, None)
    tracked = np.array([recentre_head(1.5, centred, cam, noise, rng) for _ in range(2000)])
    assert math.degrees((tracked - base).std()) == pytest.approx(2.0, rel=0.1)
    reads = np.array([read_pan(1.5, noise, rng) for _ in range(2000)])
    assert math.degrees((reads - 1.5).std()) == pytest.approx(1.0, rel=0.1)


def test_bad_perception_noise_raises() -> None:
    with pytest.raises(EvaluationError, match="corner_px: must be a finite"):
        PerceptionNoise(corner_px=-1)
    with pytest.raises(EvaluationError, match="miss_prob: must be <= 1"):
        PerceptionNoise(miss_prob=2)


@pytest.mark.parametrize(
    ("preset", "goal", "cells", "low", "high"),
    [
        (
            "dock-forward",
            forward_goal,
            [(0, p, a) for p in (6, 7) for a in (4, 5)],
            [10.0, -2.0, -0.12],
            [20.0, 2.0, 0.12],
        ),
        (
            "dock-backward",
            backward_goal,
            [(0, 0, p) for p in (4, 5, 6, 7)],
            [11.0, 11.0, math.radians(78.0)],
            [18.0, 18.0, math.radians(102.0)],
        ),
    ],
)
def test_default_goal_tests_are_the_presets_goal_cells(
    preset: str, goal: object, cells: list[tuple[int, ...]], low: list[float], high: list[float]
) -> None:
    from dockrl.datasets.spec.discretizer import Discretizer

    cell_test = CellGoalTest(Discretizer.from_preset(preset), cells)
    states = np.random.default_rng(0).uniform(low, high, size=(3000, 3))
    mine = [goal(s) for s in states]  # type: ignore[operator]
    ref = [cell_test(s) for s in states]
    assert mine == ref
    assert 200 < sum(ref) < 2800  # both sides of every edge are sampled


def test_cell_goal_test_with_the_preset_discretizer() -> None:
    from dockrl.datasets.spec.discretizer import Discretizer
    from dockrl.evaluation.envs.docking.perception import CellGoalTest

    disc = Discretizer.from_preset("dock-backward")
    goal = CellGoalTest(disc, [(0, 0, 6)])
    pan = disc.centers(np.array([0, 0, 6]))[2]
    assert goal(np.array([14.0, 14.0, pan]))
    assert not goal(np.array([np.nan, 14.0, pan]))  # absent marker -> absent bin
    assert not goal(np.array([14.0, 20.0, pan]))
    with pytest.raises(EvaluationError, match="cells: need at least one goal cell"):
        CellGoalTest(disc, [])
    with pytest.raises(EvaluationError, match="cells: all cells need the same number"):
        CellGoalTest(disc, [(0, 0, 6), (0, 0)])

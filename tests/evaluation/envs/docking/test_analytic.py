"""Tests of dockrl.evaluation.envs.docking.analytic, including agreement with the rendered mode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.analytic import AnalyticModel, AnalyticPerception
from dockrl.evaluation.envs.docking.aruco import RenderedPerception
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.perception import (
    DETECTOR_MAX_VIEW_DEG,
    HEAD_PAN_LIMIT,
    backward_state,
    drop_oblique,
    forward_state,
    markers_bearing,
    view_angle_deg,
)
from dockrl.evaluation.envs.docking.scenario import MARKERS

#: forward poses (head fixed) and backward poses (head tracking) within the tasks' workspaces
FORWARD_POSES = [
    (0.40, 0.0, math.pi),
    (0.38, 0.08, math.pi - 0.05),
    (0.30, -0.06, math.pi - 0.1),
    (0.22, 0.02, math.pi - 0.1),
    (0.15, 0.0, math.pi),
    (0.17, -0.015, math.pi + 0.08),
]
BACKWARD_POSES = [
    (0.39, 0.05, math.pi / 2),
    (0.30, 0.10, math.pi / 2 + 0.15),
    (0.20, 0.03, math.pi / 2 - 0.1),
    (0.14, 0.0, math.pi / 2),
]


@pytest.fixture(scope="module")
def rendered() -> RenderedPerception:
    r = RenderedPerception(CameraModel(320, 240))
    yield r  # type: ignore[misc]
    r.close()


def test_rendered_and_analytic_agree_forward(rendered: RenderedPerception) -> None:
    """Same variables on the same poses; the rendered pipeline's own error (pixel
    aliasing of ~20 px markers: ~2% in distance at 320x240) sets the tolerance."""
    cam = rendered.camera
    analytic = AnalyticPerception(cam)
    d_err, phi_err = [], []
    for pose in FORWARD_POSES:
        det_r = rendered.detect(pose, 0.0, None)
        det_a = analytic.visible(pose, 0.0)
        assert {1, 2} <= set(det_r) and {1, 2} <= set(det_a), pose
        s_r, s_a = forward_state(det_r, cam), forward_state(det_a, cam)
        assert s_r is not None and s_a is not None
        assert s_r[0] == pytest.approx(s_a[0], rel=0.07), pose
        assert s_r[1] == pytest.approx(s_a[1], abs=3.0), pose
        assert s_r[2] == pytest.approx(s_a[2], abs=0.01), pose
        d_err.append(s_r[0] / s_a[0] - 1)
        phi_err.append(s_r[1] - s_a[1])
    assert np.mean(np.abs(d_err)) < 0.03
    assert np.sqrt(np.mean(np.square(phi_err))) < 1.5


def test_rendered_and_analytic_agree_backward(rendered: RenderedPerception) -> None:
    cam = rendered.camera
    analytic = AnalyticPerception(cam)
    for pose in BACKWARD_POSES:
        pan = max(-HEAD_PAN_LIMIT, min(HEAD_PAN_LIMIT, markers_bearing(pose)))
        s_r = backward_state(rendered.detect(pose, pan, None), cam, pan)
        s_a = backward_state(analytic.visible(pose, pan), cam, pan)
        np.testing.assert_allclose(s_r, s_a, rtol=0.07, err_msg=str(pose))


def test_analytic_corner_noise_and_seeding() -> None:
    cam = CameraModel()
    p = AnalyticPerception(cam, AnalyticModel(corner_px=0.5))
    pose = (0.40, 0.0, math.pi)
    clean = p.visible(pose, 0.0)
    noisy = [p.detect(pose, 0.0, np.random.default_rng(s))[1] - clean[1] for s in range(300)]
    assert np.std(noisy) == pytest.approx(0.5, rel=0.1)
    a = p.detect(pose, 0.0, np.random.default_rng(7))
    b = p.detect(pose, 0.0, np.random.default_rng(7))
    assert all(np.array_equal(a[k], b[k]) for k in a)


def test_detection_limits() -> None:
    cam = CameraModel()
    p = AnalyticPerception(cam)
    # too far: the small markers get too small (3 cm at 1.2 m is ~7 px)
    assert sorted(p.visible((1.2, 0.0, math.pi), 0.0)) == [0]
    # seen too obliquely (> 80° from the marker normal)
    assert p.visible((0.05, 0.45, -math.pi / 2 - 0.1), 0.0) == {}
    # the robot's detector: "Tilt: +/- 60 deg"; 55° is seen, 65° is not
    for deg, seen in ((55.0, True), (65.0, False)):
        a = math.radians(deg)
        pose = (0.35 * math.cos(a), 0.35 * math.sin(a), a + math.pi)  # facing marker 0
        view = view_angle_deg(pose, MARKERS[0], cam)
        assert view == pytest.approx(deg, abs=1.0)
        assert (0 in p.visible(pose, 0.0)) is seen
    # partly out of the image
    left_edge = p.visible((0.40, 0.0, math.pi - math.radians(26)), 0.0)
    assert 2 in left_edge and 1 not in left_edge
    # marginal sizes are detected at the configured rate
    model = AnalyticModel(min_side_px=5, sure_side_px=30, p_marginal=0.3)
    marg = AnalyticPerception(cam, model)
    rng = np.random.default_rng(0)
    hits = [1 in marg.visible((0.40, 0.0, math.pi), 0.0, rng) for _ in range(1000)]
    assert np.mean(hits) == pytest.approx(0.3, abs=0.05)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"corner_px": -1.0}, "corner_px: must be a finite"),
        ({"p_marginal": 1.5}, "p_marginal: must be <= 1"),
        ({"min_side_px": 10.0, "sure_side_px": 8.0}, "sure_side_px: must be >= min_side_px"),
    ],
)
def test_bad_model_raises(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(EvaluationError, match=match):
        AnalyticModel(**kwargs)


def test_rendered_mode_is_capped_at_the_detectors_view_angle(
    rendered: RenderedPerception,
) -> None:
    # ArUco alone finds the big marker at 70° off its normal; the robot's detector not
    a = math.radians(70.0)
    pose = (0.35 * math.cos(a), 0.35 * math.sin(a), a + math.pi)
    raw = rendered.detector.detect(rendered.world.render(pose, 0.0))
    assert 0 in raw
    assert 0 not in rendered.detect(pose, 0.0, None)
    assert rendered.max_view_deg == DETECTOR_MAX_VIEW_DEG
    assert drop_oblique(raw, pose, rendered.camera, 75.0).keys() == raw.keys()

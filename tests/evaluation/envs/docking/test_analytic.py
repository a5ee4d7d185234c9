"""Tests of dockrl.evaluation.envs.docking.analytic, including agreement with the rendered mode."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.analytic import (
    EXACT_MODEL,
    OLD_MODEL,
    ROW_SNAP_MODEL,
    SIZE_BIAS_MODEL,
    AnalyticModel,
    AnalyticPerception,
)
from dockrl.evaluation.envs.docking.aruco import RenderedPerception
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.perception import (
    DETECTOR_MAX_VIEW_DEG,
    backward_state,
    centred_pan,
    drop_oblique,
    forward_state,
    view_angle_deg,
)
from dockrl.evaluation.envs.docking.scenario import FORWARD, MARKER_FACE_OFFSET_M, MARKERS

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


#: the first issue-22 attempt: size bias, but no aliasing (too clean along a rollout)
NO_ALIASING = replace(SIZE_BIAS_MODEL, aliasing_px=0.0)

#: 64 forward start poses (the test starts' distribution: 37-43 cm, ±15° off the
#: normal, facing the markers ±5°), where an episode spends most of its steps
APPROACH = [FORWARD.sample_start(np.random.default_rng(k)) for k in range(64)]


def _errors(perception: AnalyticPerception | RenderedPerception) -> np.ndarray:
    """(d, phi) minus the exact geometry's at every approach pose (noise-free frames)."""
    cam = perception.camera
    exact = AnalyticPerception(cam, EXACT_MODEL)
    rng = np.random.default_rng(0)
    rows = []
    for pose in APPROACH:
        s = forward_state(perception.detect(pose, 0.0, rng), cam)
        x = forward_state(exact.visible(pose, 0.0), cam)
        assert s is not None and x is not None, pose
        rows.append((s - x)[:2])
    return np.array(rows)


def _agrees(model: AnalyticModel, rendered_err: np.ndarray) -> bool:
    err = _errors(AnalyticPerception(CameraModel(), model))
    bias_ok = abs(err[:, 0].mean() - rendered_err[:, 0].mean()) < 0.3
    ratio = err.std(axis=0) / rendered_err.std(axis=0)
    return bool(bias_ok and np.all((ratio > 0.75) & (ratio < 1.33)))


def test_surrogate_matches_the_camera_on_what_decides_an_episode(
    rendered: RenderedPerception,
) -> None:
    """The guard of issue 22: the state error each mode makes along the approach (the
    start range, where the distance bins are decided) -- its bias in d and its spread
    over distinct poses in d and phi, which a rollout meets as step-to-step noise. The
    renderer's error is a bias (~20 px markers drawn ~0.35 px small: d +0.7 cm at
    40 cm) plus aliasing (σ ≈ 1.2 cm in phi there); the pre-issue-22 model lacked the
    bias, the first fix lacked the aliasing: both fail the same check."""
    rendered_err = _errors(rendered)
    assert rendered_err[:, 0].mean() > 0.4  # the renderer's bias is there to be matched
    assert _agrees(AnalyticModel(), rendered_err)
    assert not _agrees(OLD_MODEL, rendered_err)
    assert not _agrees(NO_ALIASING, rendered_err)


def _heights(det: dict[int, Any]) -> dict[int, float]:
    return {k: 0.5 * float(q[3, 1] - q[0, 1] + q[2, 1] - q[1, 1]) for k, q in det.items()}


def test_surrogate_draws_the_renderers_heights_pose_by_pose(rendered: RenderedPerception) -> None:
    """The guard of issue 22's second round: the small markers' apparent heights (what d,
    phi and the backward sizes are computed from) are the renderer's *at each pose*, not
    only in bias and spread. The renderer snaps the rows to a staircase (2 px steps, the
    markers at camera height); issue 22's first model drew a random aliasing with the
    right spread instead, and misses at most poses -- which along a rollout is what
    decides phi at frontal views (both markers snap alike, phi ≈ 0, unlike two independent
    draws)."""
    cam = rendered.camera
    poses = [(p, 0.0) for p in APPROACH[:32]] + [(p, centred_pan(p)) for p in BACKWARD_POSES]

    def close_rate(model: AnalyticModel) -> float:
        analytic = AnalyticPerception(cam, model)
        close = total = 0
        for pose, pan in poses:
            hr = _heights(rendered.detect(pose, pan, None))
            ha = _heights(analytic.visible(pose, pan))
            for k in set(hr) & set(ha) - {0}:
                total += 1
                close += abs(hr[k] - ha[k]) < 0.1
        assert total > 60
        return close / total

    assert close_rate(AnalyticModel()) > 0.85
    assert close_rate(SIZE_BIAS_MODEL) < 0.35
    assert close_rate(OLD_MODEL) < 0.35


def test_row_snap_puts_the_rows_on_the_grid() -> None:
    """Top corners at ``k + f``, bottom ones at ``k + 1 - f`` (f the refinement inset):
    the height of a marker centred on the centre row moves in 2 px steps."""
    cam = CameraModel()
    p = AnalyticPerception(cam, replace(AnalyticModel(), aliasing_px=0.0))
    exact = AnalyticPerception(cam, replace(EXACT_MODEL, face_offset_m=MARKER_FACE_OFFSET_M))
    heights = []
    for x in np.linspace(0.30, 0.45, 40):
        q = p.visible((float(x), 0.0, math.pi), 0.0)[1]
        frac_top, frac_bottom = np.mod(q[:2, 1], 1.0), np.mod(q[2:, 1], 1.0)
        np.testing.assert_allclose(frac_top, 0.5 + 0.58 / 3)  # the 3 px window at ~20 px
        np.testing.assert_allclose(frac_bottom, 0.5 - 0.58 / 3)
        np.testing.assert_allclose(q[:, 0], exact.visible((float(x), 0.0, math.pi), 0.0)[1][:, 0])
        heights.append(_heights({1: q})[1])
    steps = np.unique(np.round(np.diff(heights), 6))
    np.testing.assert_allclose(steps, [-2.0, 0.0])  # farther: smaller, in whole steps


def _height_rms(rendered: RenderedPerception, model: AnalyticModel, poses: list[Any]) -> float:
    """RMS (px) of the small markers' height, model minus renderer, over ``poses``."""
    analytic = AnalyticPerception(rendered.camera, model)
    diffs = []
    for pose, pan in poses:
        hr = _heights(rendered.detect(pose, pan, None))
        ha = _heights(analytic.visible(pose, pan))
        diffs += [ha[k] - hr[k] for k in set(hr) & set(ha) - {0}]
    assert len(diffs) > 80
    return float(np.sqrt(np.mean(np.square(diffs))))


@pytest.mark.parametrize("near, far", [(0.125, 0.16), (0.16, 0.22), (0.30, 0.42)])
def test_surrogate_heights_from_the_start_to_the_contacts(
    rendered: RenderedPerception, near: float, far: float
) -> None:
    """The guard of issue 22's third round: backward poses from the start range (~20 px
    markers) to the contacts (50-67 px), the head on the markers. The renderer draws the
    marker quads 1 mm in front of the panel; projected from there, the rows snap at the
    pixel boundary itself and the heights are the renderer's to a few hundredths of a
    pixel (RMS < 0.1 px). The second round projected from the panel face and fitted a
    snap threshold growing with the height instead: it misses a row by a whole pixel at
    some poses of every band (RMS 0.16-0.21 px)."""
    rng = np.random.default_rng(0)
    poses = []
    for _ in range(60):
        x, y = float(rng.uniform(near, far)), float(rng.uniform(-0.02, 0.02))
        pose = (x, y, math.pi / 2 + float(rng.uniform(-0.1, 0.1)))
        poses.append((pose, centred_pan(pose)))
    assert _height_rms(rendered, AnalyticModel(), poses) < 0.1
    assert _height_rms(rendered, ROW_SNAP_MODEL, poses) > 0.12


def test_aliasing_is_a_function_of_the_pose() -> None:
    p = AnalyticPerception(CameraModel())
    pose = (0.40, 0.02, math.pi)
    a, b = p.detect(pose, 0.0, None), p.detect(pose, 0.0, np.random.default_rng(3))
    assert all(np.array_equal(a[k], b[k]) for k in a)  # the same pose, the same frame
    c = p.detect((0.40, 0.02 + 1e-4, math.pi), 0.0, None)
    moved = np.concatenate([c[k] - a[k] for k in a]).ravel()
    assert np.std(moved) > 0.2  # a different pose aliases anew


def test_rendered_and_analytic_agree_backward(rendered: RenderedPerception) -> None:
    cam = rendered.camera
    analytic = AnalyticPerception(cam)
    for pose in BACKWARD_POSES:
        pan = centred_pan(pose)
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
        ({"size_bias_px": (0.0, math.nan)}, "size_bias_px: must be two finite numbers"),
        ({"size_bias_px": (0.0,)}, "size_bias_px: must be two finite numbers"),
        ({"size_bias_clip_px": (0.2, -0.2)}, "size_bias_clip_px: low > high"),
    ],
)
def test_bad_model_raises(kwargs: dict[str, Any], match: str) -> None:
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


def test_size_bias_scales_the_quad_about_its_centre() -> None:
    cam = CameraModel()
    pose = (0.40, 0.0, math.pi)
    plain = AnalyticPerception(
        cam, AnalyticModel(size_bias_px=(0.0, 0.0), aliasing_px=0.0, row_snap=False)
    ).visible(pose, 0.0)
    biased = AnalyticPerception(
        cam, AnalyticModel(size_bias_px=(-0.5, 0.0), aliasing_px=0.0, row_snap=False)
    ).visible(pose, 0.0)
    h = 0.5 * (
        np.linalg.norm(plain[1][3] - plain[1][0]) + np.linalg.norm(plain[1][2] - plain[1][1])
    )
    hb = 0.5 * (
        np.linalg.norm(biased[1][3] - biased[1][0]) + np.linalg.norm(biased[1][2] - biased[1][1])
    )
    assert hb - h == pytest.approx(-0.45)  # clipped at size_bias_clip_px[0]
    np.testing.assert_allclose(biased[1].mean(axis=0), plain[1].mean(axis=0))

"""Tests of dockrl.evaluation.envs.docking.camera: pinhole intrinsics and projection."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.camera import CameraModel


def test_projection_geometry() -> None:
    cam = CameraModel(width=320, height=240)
    pose = (1.0, 2.0, math.pi / 2)  # facing +y
    # a point 1 m ahead, 0.1 m to the right (+x when facing +y) and 0.05 m up
    u, v = cam.project(np.array([[1.1, 3.0, cam.mount_height + 0.05]]), pose)[0]
    assert u == pytest.approx(cam.cx + cam.focal_px * 0.1)
    assert v == pytest.approx(cam.cy - cam.focal_px * 0.05)
    # panning the head left by the bearing centres it
    bearing = -math.atan2(0.1, 1.0)
    u2, _ = cam.project(np.array([[1.1, 3.0, cam.mount_height]]), pose, pan=bearing)[0]
    assert u2 == pytest.approx(cam.cx, abs=1e-9)
    assert cam.bearing(u) == pytest.approx(bearing)


def test_points_behind_are_nan() -> None:
    cam = CameraModel()
    px = cam.project(np.array([[-1.0, 0.0, 0.3], [1.0, 0.0, 0.3]]), (0.0, 0.0, 0.0))
    assert np.isnan(px[0]).all() and np.isfinite(px[1]).all()


def test_fov_and_scaling() -> None:
    small, big = CameraModel(160, 120), CameraModel(640, 480)
    assert big.focal_px == pytest.approx(4 * small.focal_px)
    assert math.degrees(small.hfov) == pytest.approx(61.0, abs=0.1)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"width": 8}, "render_size: must be within"),
        ({"width": 320.5}, "render_size: width and height must be integers"),
        ({"vfov_deg": 180.0}, "vfov_deg: must be in"),
    ],
)
def test_bad_camera_raises(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(EvaluationError, match=match):
        CameraModel(**kwargs)  # type: ignore[arg-type]

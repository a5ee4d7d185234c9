"""Tests of dockrl.evaluation.envs.docking.scenario: geometry, goals, collisions, starts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.scenario import (
    BACKWARD,
    BIG_MARKER,
    BIG_MARKER_RISE,
    CAMERA_HEIGHT,
    DEFAULT_GEOMETRY,
    FORWARD,
    LEFT_ID,
    MARKER_HALF_SPACING,
    MARKERS,
    RIGHT_ID,
    SMALL_MARKER,
    Box2D,
    StationGeometry,
)


def test_marker_layout() -> None:
    by_id = {m.marker_id: m for m in MARKERS}
    assert by_id[LEFT_ID].y < 0 < by_id[RIGHT_ID].y
    assert by_id[0].size > by_id[LEFT_ID].size == by_id[RIGHT_ID].size
    c = by_id[LEFT_ID].corners()
    # TL, TR, BR, BL seen from the front (viewer's right is +y)
    assert c[0, 1] < c[1, 1] and c[0, 2] > c[3, 2] and (c[:, 0] == 0).all()


@pytest.mark.parametrize("scenario", [FORWARD, BACKWARD])
def test_goal_pose_is_valid(scenario: object) -> None:
    s = scenario
    assert s.at_goal(s.goal_pose)  # type: ignore[attr-defined]
    assert not s.collides(s.goal_pose)  # type: ignore[attr-defined]
    assert s.in_workspace(s.goal_pose)  # type: ignore[attr-defined]


def test_forward_tolerances() -> None:
    gx, gy, gyaw = FORWARD.goal_pose
    # the noise-free image of the dock-forward goal cell (see test_envs.py)
    assert FORWARD.at_goal((gx + 0.021, gy - 0.034, gyaw + math.radians(8.4)))
    assert not FORWARD.at_goal((gx + 0.023, gy, gyaw))
    # towards the panel the goal cell (d < 15 clips into bin 0) reaches the collision line
    assert FORWARD.at_goal((gx - 0.049, gy, gyaw))
    assert not FORWARD.at_goal((gx - 0.051, gy, gyaw))
    assert not BACKWARD.at_goal((0.14 - 0.021, 0.0, math.pi / 2))  # backward stays symmetric
    assert not FORWARD.at_goal((gx, gy + 0.036, gyaw))
    assert not FORWARD.at_goal((gx, gy, gyaw - math.radians(8.6)))
    # yaw wraps: pi and -pi are the same heading
    assert FORWARD.at_goal((gx, gy, -math.pi))


def test_collisions() -> None:
    assert FORWARD.collides((0.09, 0.0, math.pi))
    assert not FORWARD.collides((0.11, 0.0, math.pi))
    # backward: backing past the contact tolerance hits the charging block
    assert not BACKWARD.collides((0.14, -0.014, math.pi / 2))
    assert BACKWARD.collides((0.14, -0.016, math.pi / 2))
    assert not BACKWARD.collides((0.40, -0.10, math.pi / 2))  # beside the block
    # backward: the panel at the left shoulder, minimal camera distance ~13 cm
    assert BACKWARD.collides((0.129, 0.05, math.pi / 2))
    assert not BACKWARD.collides((0.131, 0.05, math.pi / 2))
    assert BACKWARD.collides((0.14, 0.05, math.pi / 2), margin=0.02)


def test_box_distance() -> None:
    b = Box2D(0.0, 1.0, 0.0, 1.0)
    assert b.distance(0.5, 0.5) == 0.0
    assert b.distance(2.0, 2.0) == pytest.approx(math.sqrt(2))


@pytest.mark.parametrize("scenario", [FORWARD, BACKWARD])
def test_start_distribution(scenario: object) -> None:
    s = scenario
    rng = np.random.default_rng(0)
    poses = np.array([s.sample_start(rng) for _ in range(300)])  # type: ignore[attr-defined]
    dist = np.hypot(poses[:, 0], poses[:, 1])
    assert dist.min() >= 0.36 and dist.max() <= 0.43
    assert dist.std() > 0.01 and poses[:, 2].std() > 0.03


def test_default_geometry_is_the_simulator_station() -> None:
    g = DEFAULT_GEOMETRY
    assert (g.marker_size, g.marker_spacing, g.marker_offset_y) == (
        SMALL_MARKER,
        2 * MARKER_HALF_SPACING,
        0.0,
    )
    by_id = {m.marker_id: m for m in g.markers()}
    # exactly the constants the simulator had before the geometry was a parameter
    assert (by_id[LEFT_ID].y, by_id[RIGHT_ID].y) == (-0.035, 0.035)
    assert by_id[0].z == CAMERA_HEIGHT + 0.075 and by_id[0].size == BIG_MARKER
    assert g.markers() == MARKERS and g.is_default
    assert BACKWARD.with_geometry(g) == BACKWARD and BACKWARD.marker_centre_y == 0.0


def test_geometry_places_the_markers() -> None:
    g = StationGeometry(marker_size=0.04, marker_spacing=0.09, marker_offset_y=-0.01)
    by_id = {m.marker_id: m for m in g.markers()}
    assert by_id[LEFT_ID].y == pytest.approx(-0.055) and by_id[RIGHT_ID].y == pytest.approx(0.035)
    assert by_id[LEFT_ID].size == by_id[RIGHT_ID].size == 0.04
    assert (by_id[0].y, by_id[0].z, by_id[0].size) == (
        -0.01,
        CAMERA_HEIGHT + BIG_MARKER_RISE,
        BIG_MARKER,
    )
    scen = BACKWARD.with_geometry(g)
    assert not g.is_default and scen.marker_centre_y == pytest.approx(-0.01)
    # the goal pose, the contacts and the tolerances stay
    assert (scen.goal_pose, scen.tol_xy, scen.obstacles) == (
        BACKWARD.goal_pose,
        BACKWARD.tol_xy,
        BACKWARD.obstacles,
    )


def test_starts_are_sampled_about_the_markers_centre() -> None:
    scen = FORWARD.with_geometry(StationGeometry(marker_offset_y=0.02))
    a = FORWARD.sample_start(np.random.default_rng(3))
    b = scen.sample_start(np.random.default_rng(3))
    assert (b[0], b[2]) == (a[0], a[2]) and b[1] == pytest.approx(a[1] + 0.02)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"marker_size": 0.0}, r"^marker_size: must be > 0 \(m\), got 0.0"),
        ({"marker_size": "3cm"}, r"^marker_size: expected a number \(m\), got '3cm'"),
        ({"marker_size": True}, r"^marker_size: expected a number"),
        ({"marker_spacing": math.nan}, r"^marker_spacing: must be finite \(m\), got nan"),
        ({"marker_offset_y": math.inf}, r"^marker_offset_y: must be finite"),
        (
            {"marker_spacing": 0.04},
            r"^marker_spacing: must be >= 0.045 m \(the markers' side with their quiet zones",
        ),
        (
            {"marker_offset_y": 0.2},
            r"^marker_offset_y: the pair must stay on the panel \(\|y\| <= 0.25 m\)",
        ),
        ({"marker_spacing": 0.47}, r"^marker_spacing: the pair must stay on the panel"),
    ],
)
def test_bad_geometry_names_the_field(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(EvaluationError, match=match):
        StationGeometry(**kwargs)  # type: ignore[arg-type]

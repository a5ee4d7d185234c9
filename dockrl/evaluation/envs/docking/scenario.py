"""Docking geometry and outcome tests (pure numpy): station, markers, goals, workspace.

World frame: metres, z up. The station's marker panel is the plane x = 0
facing +x; the markers' centre line is at camera height, at y = 0 for the
default station (:class:`StationGeometry` holds the open marker geometry:
size, spacing, the pair's offset along the panel; the envs take it as
``marker_size``, ``marker_spacing``, ``marker_offset_y``). Seen from the
front, the *left* small marker (ArUco id 1) is at y < 0 and the *right* one
(id 2) at y > 0 of the pair's midpoint; the big marker (id 0) is above them (only the coarse
approach, which is not simulated, would use it).

* Forward docking (grasping): the robot faces the panel; goal: camera 15 cm
  in front of the panel, centred, facing it -- pose ``(0.15, 0, pi)``.
* Backward docking (recharging): the robot stands with its left shoulder
  to the panel (yaw pi/2, head turned ~90° left to look at the markers) and
  backs onto the charging contacts on the block behind it; contact pose
  ``(0.14, 0, pi/2)``.

>>> FORWARD.goal_pose
(0.15, 0.0, 3.141592653589793)
>>> FORWARD.at_goal((0.155, -0.01, math.pi - 0.05))
True
>>> FORWARD.at_goal((0.175, 0.0, math.pi))
False
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.robot import Pose, wrap_angle


@dataclass(frozen=True)
class Marker:
    """One square ArUco marker on the panel plane x = 0, facing +x."""

    marker_id: int
    y: float
    z: float
    size: float

    def corners(self) -> NDArray[np.float64]:
        """World corners (4, 3) in ArUco order: top-left, top-right, bottom-right,
        bottom-left as seen from the front (the viewer's right is +y)."""
        h = self.size / 2.0
        return np.array(
            [
                [0.0, self.y - h, self.z + h],
                [0.0, self.y + h, self.z + h],
                [0.0, self.y + h, self.z - h],
                [0.0, self.y - h, self.z - h],
            ]
        )

    @property
    def centre(self) -> NDArray[np.float64]:
        """World centre (3,)."""
        return np.array([0.0, self.y, self.z])


@dataclass(frozen=True)
class Box2D:
    """An axis-aligned obstacle footprint ``[x0, x1] x [y0, y1]`` (m)."""

    x0: float
    x1: float
    y0: float
    y1: float

    def distance(self, x: float, y: float) -> float:
        """Distance from a point to the box (0 inside).

        >>> Box2D(0, 1, 0, 1).distance(2.0, 0.5)
        1.0
        """
        dx = max(self.x0 - x, 0.0, x - self.x1)
        dy = max(self.y0 - y, 0.0, y - self.y1)
        return math.hypot(dx, dy)


#: Camera mount height (m); the markers' centres are at this height.
CAMERA_HEIGHT = 0.30
SMALL_MARKER = 0.03
BIG_MARKER = 0.08
#: Half the centre-to-centre spacing of the two small markers (m). 7 cm
#: spacing keeps both markers (with their quiet zones) inside the NAO's 61°
#: horizontal field of view at the forward goal (15 cm) for yaw errors up to
#: about ±9°, i.e. over the whole goal tolerance; with 10 cm spacing a 5° yaw
#: at the goal already pushed the outer marker out of view. It also makes the
#: forward goal cell |phi| <= 1 cm (phi ~ 7 cm * sin(yaw)) mean |yaw| <= 8.2°,
#: the goal's yaw tolerance.
MARKER_HALF_SPACING = 0.035

#: Height (m) of the big marker's centre above the small pair's (only the coarse
#: approach, which is not simulated, would use it: not an open parameter).
BIG_MARKER_RISE = 0.075
#: White quiet zone around a marker on the panel, as a fraction of its side
#: (each edge; the detector needs it). ``markers.BORDER_FRACTION`` is this.
QUIET_ZONE_FRACTION = 0.25
#: The marker panel (and the station body behind it).
PANEL = Box2D(-0.10, 0.0, -0.25, 0.25)
#: The marker quads sit this far (m) in front of the panel face (x = 0), against
#: z-fighting; the rendered world draws them there and the analytic model projects
#: their corners from there (a 1 mm nearer plane: +0.6 % apparent size at 16 cm).
MARKER_FACE_OFFSET_M = 0.001


@dataclass(frozen=True)
class StationGeometry:
    """The station's marker geometry that the paper leaves open (m).

    ``marker_size``: the side of each small marker (its black square, without
    the quiet zone); ``marker_spacing``: the centre-to-centre distance of the
    two small markers; ``marker_offset_y``: where the pair's midpoint sits
    along the panel (+y) relative to the goal pose's line y = 0 (forward: the
    grasp position; backward: the contact pose). The big marker stays
    ``BIG_MARKER_RISE`` above the pair's midpoint. Validated on construction
    (:class:`~dockrl.errors.EvaluationError` naming the field): finite sizes
    > 0, the two markers' quiet zones do not overlap, everything on the panel.
    The defaults are the simulator's station (docs/simulator.md).

    >>> [round(m.y, 3) for m in StationGeometry(marker_offset_y=0.01).markers()]
    [0.01, -0.025, 0.045]
    """

    marker_size: float = SMALL_MARKER
    marker_spacing: float = 2 * MARKER_HALF_SPACING
    marker_offset_y: float = 0.0

    def __post_init__(self) -> None:
        for name in ("marker_size", "marker_spacing", "marker_offset_y"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                msg = f"{name}: expected a number (m), got {value!r}"
                raise EvaluationError(msg)
            if not math.isfinite(value):
                msg = f"{name}: must be finite (m), got {value!r}"
                raise EvaluationError(msg)
        if self.marker_size <= 0:
            msg = f"marker_size: must be > 0 (m), got {self.marker_size!r}"
            raise EvaluationError(msg)
        outer = self.marker_size * (1 + 2 * QUIET_ZONE_FRACTION)  # with its quiet zone
        if self.marker_spacing < outer:
            msg = (
                f"marker_spacing: must be >= {outer:.4g} m (the markers' side with their quiet "
                f"zones: they would overlap), got {self.marker_spacing!r}"
            )
            raise EvaluationError(msg)
        half_panel = 0.5 * (PANEL.y1 - PANEL.y0)
        reach = abs(self.marker_offset_y) + 0.5 * self.marker_spacing + 0.5 * outer
        if reach > half_panel:
            centred_fits = reach - abs(self.marker_offset_y) <= half_panel
            name = "marker_offset_y" if centred_fits else "marker_spacing"
            msg = (
                f"{name}: the pair must stay on the panel (|y| <= {half_panel} m), "
                f"its outer edge is at {reach:.4g} m (marker_offset_y={self.marker_offset_y!r}, "
                f"marker_spacing={self.marker_spacing!r}, marker_size={self.marker_size!r})"
            )
            raise EvaluationError(msg)

    @property
    def is_default(self) -> bool:
        """The simulator's station (the module constants)."""
        return self == DEFAULT_GEOMETRY

    def markers(self) -> tuple[Marker, ...]:
        """The big marker and the two small ones (ids 0, 1 = left, 2 = right)."""
        half, o = 0.5 * self.marker_spacing, self.marker_offset_y
        return (
            Marker(0, o, CAMERA_HEIGHT + BIG_MARKER_RISE, BIG_MARKER),
            Marker(1, o - half, CAMERA_HEIGHT, self.marker_size),
            Marker(2, o + half, CAMERA_HEIGHT, self.marker_size),
        )


DEFAULT_GEOMETRY = StationGeometry()
#: The docking envs' keyword arguments of the geometry (StationGeometry's fields).
GEOMETRY_KEYS: tuple[str, ...] = ("marker_size", "marker_spacing", "marker_offset_y")
MARKERS: tuple[Marker, ...] = DEFAULT_GEOMETRY.markers()
#: Ids of the two small markers used for precise docking: (left, right).
LEFT_ID, RIGHT_ID = 1, 2

#: The charging block behind the robot at the backward contact pose.
CHARGER = Box2D(0.04, 0.24, -0.30, -0.085)


@dataclass(frozen=True)
class Scenario:
    """Geometry constants, goal tolerance, workspace and start distribution of one task.

    ``at_goal(pose)`` is the *true* success test. ``start_*`` describe the
    random start poses (about 40 cm from the markers, where the paper's
    coarse approach hands over): camera distance to the markers' centre in
    ``start_distance``,
    the direction (rad) of the start position seen from the markers' centre in
    ``start_direction``, then the yaw: ``nominal_yaw`` (``None``: facing the
    markers' centre, turned by ``face_offset``) plus a uniform jitter of
    ``start_yaw_jitter`` (:meth:`nominal_yaw_at`).
    ``clearances`` (m), one per obstacle, replace ``robot_radius`` for that
    obstacle (:meth:`clearance`). ``tol_dx_min`` (m, <= 0) is the
    tolerance's lower bound on ``dx`` when it differs from ``-tol_xy[0]``.
    ``start_pan`` is the head's joint angle at the hand-over (backward:
    turned 90° left, the face towards the landmark); from there the head
    tracker follows what it detects.
    """

    name: str
    goal_pose: Pose
    tol_xy: tuple[float, float]
    tol_yaw: float
    robot_radius: float
    obstacles: tuple[Box2D, ...]
    workspace: tuple[float, float, float, float]
    start_distance: tuple[float, float]
    start_direction: tuple[float, float]
    start_yaw_jitter: float
    nominal_yaw: float | None
    head_tracking: bool
    start_pan: float = 0.0
    tol_dx_min: float | None = None
    face_offset: float = 0.0
    clearances: tuple[float, ...] | None = None
    markers: tuple[Marker, ...] = field(default=MARKERS)

    @property
    def marker_centre_y(self) -> float:
        """y (m) of the small markers' midpoint (0 for the default station)."""
        ys = [m.y for m in self.markers if m.marker_id in (LEFT_ID, RIGHT_ID)]
        return 0.5 * (ys[0] + ys[1])

    def with_geometry(self, geometry: StationGeometry) -> Scenario:
        """This task at a station with ``geometry``'s markers (the goal pose, the
        contacts and the tolerances stay; the starts are about the markers' centre).

        >>> BACKWARD.with_geometry(DEFAULT_GEOMETRY) == BACKWARD
        True
        """
        return replace(self, markers=geometry.markers())

    def pose_error(self, pose: Pose) -> tuple[float, float, float]:
        """(dx, dy, dyaw) of ``pose`` from the goal pose (world axes)."""
        gx, gy, gyaw = self.goal_pose
        return (pose[0] - gx, pose[1] - gy, wrap_angle(pose[2] - gyaw))

    def at_goal(self, pose: Pose) -> bool:
        """True when ``pose`` is within the goal / contact tolerance."""
        dx, dy, dyaw = self.pose_error(pose)
        lo = -self.tol_xy[0] if self.tol_dx_min is None else self.tol_dx_min
        ok_x = lo <= dx <= self.tol_xy[0]
        return ok_x and abs(dy) <= self.tol_xy[1] and abs(dyaw) <= self.tol_yaw

    def clearance(self, index: int) -> float:
        """The smallest allowed distance (m) of the robot's pose point to obstacle ``index``.

        >>> BACKWARD.clearance(0), BACKWARD.clearance(1), FORWARD.clearance(0)
        (0.13, 0.07, 0.1)
        """
        if self.clearances is None:
            return self.robot_radius
        return self.clearances[index]

    def collides(self, pose: Pose, margin: float = 0.0) -> bool:
        """True when the robot is closer to an obstacle than its clearance (+ ``margin``)."""
        return any(
            b.distance(pose[0], pose[1]) < self.clearance(i) + margin
            for i, b in enumerate(self.obstacles)
        )

    def in_workspace(self, pose: Pose) -> bool:
        """True inside the workspace rectangle ``(x0, x1, y0, y1)``."""
        x0, x1, y0, y1 = self.workspace
        return x0 <= pose[0] <= x1 and y0 <= pose[1] <= y1

    def nominal_yaw_at(self, direction: float) -> float:
        """The start yaw before jitter for a start seen from ``direction`` (rad).

        >>> round(FORWARD.nominal_yaw_at(0.0), 6), round(BACKWARD.nominal_yaw_at(0.1), 6)
        (3.141593, 1.670796)
        """
        if self.nominal_yaw is not None:
            return self.nominal_yaw
        return direction + math.pi + self.face_offset

    def sample_start(self, rng: np.random.Generator) -> Pose:
        """A random start pose (not checked for visibility; the env retries)."""
        dist = float(rng.uniform(*self.start_distance))
        direction = float(rng.uniform(*self.start_direction))
        # the robot stands at `dist` from the markers' centre, seen from `direction`
        x, y = dist * math.cos(direction), dist * math.sin(direction)
        centre = self.marker_centre_y
        if centre != 0.0:
            y += centre
        jitter = float(rng.uniform(-self.start_yaw_jitter, self.start_yaw_jitter))
        yaw = self.nominal_yaw_at(direction) + jitter
        return (x, y, wrap_angle(yaw))


#: Yaw jitter of the start poses around the nominal heading: the paper's
#: hand-over leaves the robot *facing* the landmarks (forward) / with "its
#: left shoulder as well as its face oriented towards the landmark"
#: (backward), an alignment done with the same 9° turns, whose residual is
#: within half a turn step (±4.5°); ±5° allows a little turn noise on top.
START_YAW_JITTER = math.radians(5.0)

#: Forward docking for grasping: head fixed, goal 15 cm in front of the panel.
#: The true tolerance is the noise-free image of the preset's goal cell (d bin
#: 0, phi bins 6-7, alpha bins 4-5), measured by sampling exact poses
#: (``tests/evaluation/envs/docking/test_envs.py``): depth up to +2.18 cm (d < 17.14)
#: and, towards the panel, down to the collision line (dx >= -5 cm): the preset
#: clips d < 15 cm into bin 0, so every closer pose that does not collide is
#: in the goal cell too (``tol_dx_min``);
#: lateral up to 3.46 cm (alpha's ±4° window plus a compensating yaw --
#: (d, phi, alpha) cannot tell a small lateral offset from a yaw), yaw up to
#: 8.2° (|phi| < 1 cm with 7 cm marker spacing). The paper's Table 3 has no
#: false-positive column: reaching the perceived goal cell is success there;
#: here a false positive is a perceived goal that noise put outside the cell's
#: true region.
FORWARD = Scenario(
    name="forward",
    goal_pose=(0.15, 0.0, math.pi),
    tol_xy=(0.022, 0.035),
    tol_yaw=math.radians(8.5),
    tol_dx_min=-0.05,
    robot_radius=0.10,
    obstacles=(PANEL,),
    workspace=(0.0, 0.65, -0.35, 0.35),
    start_distance=(0.37, 0.43),
    start_direction=(math.radians(-15.0), math.radians(15.0)),
    start_yaw_jitter=START_YAW_JITTER,
    nominal_yaw=None,
    head_tracking=False,
)

#: Backward docking for recharging: left shoulder to the panel, back onto the charger.
BACKWARD = Scenario(
    name="backward",
    goal_pose=(0.14, 0.0, math.pi / 2),
    tol_xy=(0.02, 0.015),
    tol_yaw=math.radians(10.0),
    robot_radius=0.07,
    obstacles=(PANEL, CHARGER),
    # the panel at the robot's left shoulder: "The minimal allowed distance of the
    # robot's camera to the landmark is approx. 13 cm, which corresponds to the
    # robot's shoulder size plus a safety distance" (was the 7 cm disc); the
    # charger behind it keeps the 7 cm disc (the robot's back)
    clearances=(0.13, 0.07),
    workspace=(0.0, 0.65, -0.30, 0.45),
    # the camera about 40 cm from the landmarks (footnote 2: distances are measured
    # from the landmark to the camera; the size range is [13, 40] cm), in front of
    # the contact line (y >= 0: the RL phase moves "backwards" onto the contacts)
    start_distance=(0.36, 0.42),
    start_direction=(0.0, math.radians(20.0)),
    start_yaw_jitter=START_YAW_JITTER,
    # "its left shoulder as well as its face are oriented towards the landmark":
    # the markers on the robot's left, whatever the direction
    nominal_yaw=None,
    face_offset=-math.pi / 2,
    head_tracking=True,
    # "its left shoulder as well as its face are oriented towards the landmark"
    start_pan=math.pi / 2,
)

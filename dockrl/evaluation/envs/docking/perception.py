"""The paper's state variables from marker detections (shared by both perception modes).

A *detection* maps an ArUco id to its four image corners (4, 2) in OpenCV
order (top-left, top-right, bottom-right, bottom-left). Both the rendered
perception (pybullet image + ``cv2.aruco``) and the analytic one (pinhole
projection of the corners + a fitted noise model) produce detections; the
functions here turn them into states, so the two modes differ only in how
the corners come about.

* A marker's perceived distance (cm) is the pinhole model on its apparent
  height: ``f * size / h`` with ``h`` the mean length of its two vertical
  edges (robust to the horizontal foreshortening when seen at an angle).
* Forward docking ``(d, phi, alpha)``: ``d`` the mean perceived distance of
  the two small markers, ``phi = d_left - d_right`` (cm), ``alpha`` the
  horizontal angle (rad, left positive) of the midpoint of the two markers'
  centres from the optical axis. Needs both markers.
* Backward docking ``(size_left, size_right, head_pan)``: each small
  marker's perceived distance (cm) or NaN when it is not detected (the
  dataset convention: the discretizer maps NaN to the *absent* value), and
  the measured head pan (rad, left positive).

>>> marker_distance_cm(np.array([[0, 0], [20, 0], [20, 20], [0, 20]], float), 0.03, 200.0)
30.0
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from dockrl.errors import EvaluationError, PerceptionError
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.robot import Pose
from dockrl.evaluation.envs.docking.scenario import LEFT_ID, MARKERS, RIGHT_ID, Marker

#: Optional sentinel for an undetected marker (``DockBackwardEnv(absent_value=...)``)
#: for consumers that cannot take NaN; the regular range of distances is > 0.
#: ``to_nan`` maps it back to NaN.
ABSENT_SENTINEL = -1.0

Detections = dict[int, NDArray[np.float64]]
StateVec = NDArray[np.float64]

FORWARD_NAMES = ("d", "phi", "alpha")
BACKWARD_NAMES = ("size_left", "size_right", "head_pan")


@dataclass(frozen=True)
class PerceptionNoise:
    """Perception noise common to both modes (the real robot's, not the renderer's).

    ``corner_px``: σ of Gaussian noise added to every detected corner (px at
    320 px image width; scaled with the width); ``miss_prob``: probability
    that a detected marker is dropped; ``pan_track_deg``: σ of the head
    tracker's error (the markers are not exactly centred); ``pan_encoder_deg``:
    σ of the head-pan reading's error (the motor error of Section 6).
    """

    corner_px: float = 0.5
    miss_prob: float = 0.02
    pan_track_deg: float = 2.0
    pan_encoder_deg: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value) or value < 0:
                msg = f"PerceptionNoise: {f.name}: must be a finite number >= 0, got {value!r}"
                raise EvaluationError(msg)
        if self.miss_prob > 1:
            msg = f"PerceptionNoise: miss_prob: must be <= 1, got {self.miss_prob}"
            raise EvaluationError(msg)

    def to_dict(self) -> dict[str, float]:
        """Plain dict (for info / metadata)."""
        return asdict(self)


NO_PERCEPTION_NOISE = PerceptionNoise(0.0, 0.0, 0.0, 0.0)


class Perception(Protocol):
    """Anything that yields marker detections for a camera pose."""

    camera: CameraModel

    def detect(self, pose: Pose, pan: float, rng: np.random.Generator | None) -> Detections:
        """Corners of the markers seen from ``pose`` with the head at ``pan``."""
        ...


def marker_distance_cm(corners: NDArray[np.float64], size_m: float, focal_px: float) -> float:
    """Perceived distance (cm) of a marker of side ``size_m`` from its image corners."""
    c = np.asarray(corners, dtype=np.float64)
    if c.shape != (4, 2) or not np.all(np.isfinite(c)):
        msg = f"detection: corners: need a finite (4, 2) array, got shape {c.shape}"
        raise PerceptionError(msg)
    left_edge = float(np.linalg.norm(c[3] - c[0]))
    right_edge = float(np.linalg.norm(c[2] - c[1]))
    height = 0.5 * (left_edge + right_edge)
    if height <= 0:
        msg = "detection: corners: degenerate marker (zero height)"
        raise PerceptionError(msg)
    return focal_px * size_m * 100.0 / height


def _marker(marker_id: int, markers: tuple[Marker, ...]) -> Marker:
    for m in markers:
        if m.marker_id == marker_id:
            return m
    msg = f"markers: no marker with id {marker_id}"  # pragma: no cover - constant tables
    raise PerceptionError(msg)


def forward_state(
    det: Mapping[int, NDArray[np.float64]],
    camera: CameraModel,
    markers: tuple[Marker, ...] = MARKERS,
) -> StateVec | None:
    """``(d, phi, alpha)`` or None when either small marker is missing."""
    if LEFT_ID not in det or RIGHT_ID not in det:
        return None
    f = camera.focal_px
    dl = marker_distance_cm(det[LEFT_ID], _marker(LEFT_ID, markers).size, f)
    dr = marker_distance_cm(det[RIGHT_ID], _marker(RIGHT_ID, markers).size, f)
    u = 0.5 * (float(np.mean(det[LEFT_ID][:, 0])) + float(np.mean(det[RIGHT_ID][:, 0])))
    return np.array([0.5 * (dl + dr), dl - dr, camera.bearing(u)])


def backward_state(
    det: Mapping[int, NDArray[np.float64]],
    camera: CameraModel,
    head_pan: float,
    markers: tuple[Marker, ...] = MARKERS,
) -> StateVec:
    """``(size_left, size_right, head_pan)`` with NaN for a missing marker."""
    f = camera.focal_px
    out = [math.nan, math.nan, float(head_pan)]
    for slot, mid in enumerate((LEFT_ID, RIGHT_ID)):
        if mid in det:
            out[slot] = marker_distance_cm(det[mid], _marker(mid, markers).size, f)
    return np.array(out)


def to_nan(obs: NDArray[Any], sentinel: float = ABSENT_SENTINEL) -> NDArray[np.float64]:
    """Backward observation with the absent ``sentinel`` replaced by NaN.

    >>> to_nan(np.array([-1.0, 20.0, 1.5])).tolist()
    [nan, 20.0, 1.5]
    """
    out = np.array(obs, dtype=np.float64)
    sizes = out[..., :2]
    sizes[sizes == sentinel] = np.nan
    return out


#: The most oblique view (deg between the marker's normal and the viewing ray) at
#: which the robot's landmark detector finds a marker: "2-dimensional landmarks can
#: be detected only from within a small angle range" (paper, Section 7); the NAO's
#: ALLandMarkDetection documents "Tilt: +/- 60 deg" for the Naomarks the paper used.
DETECTOR_MAX_VIEW_DEG = 60.0


def view_angle_deg(pose: Pose, marker: Marker, camera: CameraModel) -> float:
    """Angle (deg) between ``marker``'s normal (+x) and the ray to the camera at ``pose``.

    >>> from dockrl.evaluation.envs.docking.camera import CameraModel
    >>> left = MARKERS[1]  # at y = -0.035, camera height
    >>> round(view_angle_deg((0.4, left.y, math.pi), left, CameraModel()), 6)
    0.0
    >>> round(view_angle_deg((0.4, left.y + 0.4, math.pi), left, CameraModel()), 6)
    45.0
    """
    ray = camera.eye(pose) - marker.centre
    cos = float(ray[0]) / max(float(np.linalg.norm(ray)), 1e-12)
    return math.degrees(math.acos(max(-1.0, min(1.0, cos))))


def drop_oblique(
    det: Detections,
    pose: Pose,
    camera: CameraModel,
    max_view_deg: float = DETECTOR_MAX_VIEW_DEG,
    markers: tuple[Marker, ...] = MARKERS,
) -> Detections:
    """``det`` without the markers seen more obliquely than ``max_view_deg``."""
    by_id = {m.marker_id: m for m in markers}
    return {
        k: v
        for k, v in det.items()
        if k not in by_id or view_angle_deg(pose, by_id[k], camera) <= max_view_deg
    }


def apply_noise(
    det: Detections, noise: PerceptionNoise, camera: CameraModel, rng: np.random.Generator
) -> Detections:
    """The real robot's perception noise on top of a detection (drops, corner jitter)."""
    out: Detections = {}
    sigma = noise.corner_px * camera.width / 320.0
    for mid in sorted(det):
        if noise.miss_prob > 0 and rng.random() < noise.miss_prob:
            continue
        c = np.asarray(det[mid], dtype=np.float64)
        out[mid] = c + sigma * rng.standard_normal(c.shape) if sigma > 0 else c.copy()
    return out


# --- goal tests on the perceived state ---------------------------------------
# The defaults are exactly the goal cells of the ``dock-forward`` / ``dock-backward``
# presets (bins are half-open [lo + k w, lo + (k + 1) w), out-of-range values
# clip into the end bins), the cells the demonstrations are rewarded in -- the
# paper's agent is rewarded in its goal state. ``tests/.../test_perception.py``
# checks them against ``CellGoalTest`` on the presets.
#: Forward: d bin 0 of 14 over [15, 45] cm (everything below 15 clips into it).
FORWARD_GOAL_D_MAX = 15.0 + 30.0 / 14.0
#: Forward: phi bins 6-7 of 14 over [-7, 7] cm: [-1, 1).
FORWARD_GOAL_PHI = 1.0
#: Forward: alpha bins 4-5 of 10 over [-0.35, 0.35] rad: [-0.07, 0.07).
FORWARD_GOAL_ALPHA = 0.07
#: Backward: both sizes in bin 0 of 10 over [13, 40] cm: below 15.7 cm.
BACKWARD_GOAL_SIZE_MAX = 13.0 + 2.7
#: Backward: head pan bins 4-7 of 15 over [70, 120] deg: [83.3, 96.7) deg.
BACKWARD_GOAL_PAN = (math.radians(70.0 + 4 * 50.0 / 15.0), math.radians(70.0 + 8 * 50.0 / 15.0))


def _in(lo: float, value: float, hi: float) -> bool:
    """Half-open bin membership ``lo <= value < hi`` (with a 1e-9 guard for the float
    edges of the preset's bins)."""
    return lo - 1e-9 <= value < hi - 1e-9


def forward_goal(state: NDArray[Any]) -> bool:
    """Default forward goal test on a perceived ``(d, phi, alpha)``: the preset's goal cells.

    >>> forward_goal(np.array([15.2, 0.3, 0.01])), forward_goal(np.array([18.0, 0.0, 0.0]))
    (True, False)
    """
    d, phi, alpha = (float(v) for v in state[:3])
    return (
        d < FORWARD_GOAL_D_MAX - 1e-9
        and _in(-FORWARD_GOAL_PHI, phi, FORWARD_GOAL_PHI)
        and _in(-FORWARD_GOAL_ALPHA, alpha, FORWARD_GOAL_ALPHA)
    )


def backward_goal(state: NDArray[Any]) -> bool:
    """Default backward goal test on a perceived ``(size_left, size_right, head_pan)``.

    >>> backward_goal(np.array([14.0, 14.5, math.pi / 2]))
    True
    >>> backward_goal(np.array([np.nan, 14.0, 1.57]))
    False
    """
    sl, sr, pan = (float(v) for v in state[:3])
    present = sl > 0 and sr > 0 and math.isfinite(sl) and math.isfinite(sr)
    lo, hi = BACKWARD_GOAL_PAN
    limit = BACKWARD_GOAL_SIZE_MAX - 1e-9
    return present and sl < limit and sr < limit and _in(lo, pan, hi)


GoalTest = Callable[[NDArray[Any]], bool]


class CellGoalTest:
    """Goal test "the perceived state falls in one of ``cells``" of a discretizer.

    ``discretizer`` is a :class:`dockrl.datasets.spec.discretizer.Discretizer` (or
    anything with ``digitize(states) -> bins``); ``cells`` are per-variable
    bin tuples. Use it to make an env end exactly on the discretizer's goal
    cell(s), e.g. the cells the demonstrations were rewarded in.

    >>> from dockrl.datasets.spec.discretizer import Discretizer
    >>> disc = Discretizer.from_preset("dock-forward")
    >>> test = CellGoalTest(disc, [(0, 6, 4), (0, 7, 5)])
    >>> test(np.array([15.5, -0.5, -0.03])), test(np.array([15.5, 0.5, -0.03]))
    (True, False)
    """

    def __init__(self, discretizer: Any, cells: Iterable[Sequence[int]]) -> None:
        self.discretizer = discretizer
        self.cells = frozenset(tuple(int(b) for b in c) for c in cells)
        if not self.cells:
            msg = "goal_test: cells: need at least one goal cell"
            raise EvaluationError(msg)
        n = len(next(iter(self.cells)))
        if any(len(c) != n for c in self.cells):
            msg = "goal_test: cells: all cells need the same number of bins"
            raise EvaluationError(msg)

    def __call__(self, state: NDArray[Any]) -> bool:
        bins = self.discretizer.digitize(np.asarray(state, dtype=np.float64)[None, :])
        return tuple(int(b) for b in np.asarray(bins)[0]) in self.cells


# --- head tracking (backward docking) ----------------------------------------
#: The NAO's HeadYaw joint limits (rad).
HEAD_PAN_LIMIT = math.radians(119.5)


def markers_bearing(pose: Pose, markers: tuple[Marker, ...] = MARKERS) -> float:
    """True bearing (rad, left positive) of the small markers' midpoint relative to the
    heading (ground truth: for the tele-operator and tests, never for the observation)."""
    left, right = _marker(LEFT_ID, markers), _marker(RIGHT_ID, markers)
    cy = 0.5 * (left.y + right.y)
    ang = math.atan2(cy - pose[1], 0.0 - pose[0]) - pose[2]
    return (ang + math.pi) % (2.0 * math.pi) - math.pi


def centred_pan(pose: Pose, markers: tuple[Marker, ...] = MARKERS) -> float:
    """The head pan (rad) that centres the small markers' midpoint, within the joint's
    limit (ground truth: a perfect tracker, for the tele-operator, benches and tests).

    >>> round(centred_pan((0.4, 0.0, math.pi)), 6)
    0.0
    >>> abs(centred_pan((0.4, 0.0, 0.0))) == HEAD_PAN_LIMIT  # behind: the joint's limit
    True
    """
    return max(-HEAD_PAN_LIMIT, min(HEAD_PAN_LIMIT, markers_bearing(pose, markers)))


def tracked_bearing(det: Mapping[int, NDArray[np.float64]], camera: CameraModel) -> float | None:
    """Image bearing (rad, left positive) of what the head tracker follows.

    The midpoint of the detected small markers' centres, or the one detected
    small marker's centre; None when neither is detected. Only the image is
    used: a real tracker can follow only what it sees.

    >>> from dockrl.evaluation.envs.docking.camera import CameraModel
    >>> cam = CameraModel()
    >>> tracked_bearing({}, cam) is None
    True
    >>> box = np.array([[150.0, 110], [170, 110], [170, 130], [150, 130]])
    >>> round(tracked_bearing({LEFT_ID: box}, cam), 4) == round(cam.bearing(160.0), 4)
    True
    """
    us = [float(np.mean(det[m][:, 0])) for m in (LEFT_ID, RIGHT_ID) if m in det]
    if not us:
        return None
    return camera.bearing(float(np.mean(us)))


def recentre_head(
    pan: float,
    det: Mapping[int, NDArray[np.float64]],
    camera: CameraModel,
    noise: PerceptionNoise,
    rng: np.random.Generator | None,
) -> float:
    """The head tracker's joint angle (rad) after a frame taken with the head at ``pan``.

    The tracker turns the head by the tracked markers' image bearing (plus
    its tracking error, σ ``pan_track_deg``) so that they are centred,
    clipped to the NAO's HeadYaw limits; when no small marker was detected it
    holds the head where it is (it has nothing to follow). No ground truth
    enters: the new angle depends on the frame and the current angle only.

    >>> from dockrl.evaluation.envs.docking.camera import CameraModel
    >>> recentre_head(1.2, {}, CameraModel(), NO_PERCEPTION_NOISE, None)
    1.2
    """
    bearing = tracked_bearing(det, camera)
    if bearing is None:
        return pan
    track = 0.0
    if rng is not None and noise.pan_track_deg > 0:
        track = math.radians(noise.pan_track_deg) * float(rng.standard_normal())
    return max(-HEAD_PAN_LIMIT, min(HEAD_PAN_LIMIT, pan + bearing + track))


def read_pan(pan: float, noise: PerceptionNoise, rng: np.random.Generator | None) -> float:
    """The head-pan reading (the state variable): the joint angle plus the encoder
    error (σ ``pan_encoder_deg``, the motor error of Section 6).

    >>> read_pan(1.5, NO_PERCEPTION_NOISE, None)
    1.5
    """
    if rng is None or noise.pan_encoder_deg == 0:
        return pan
    return pan + math.radians(noise.pan_encoder_deg) * float(rng.standard_normal())

"""ArUco detection (OpenCV >= 4.7 ``cv2.aruco.ArucoDetector``) and the rendered perception.

:class:`RenderedPerception` renders the head camera's image in the pybullet
world and detects the station's markers in it -- the slow, faithful mode of
the docking envs (the analytic mode imitates it).
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from dockrl.errors import PerceptionError
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.markers import dictionary
from dockrl.evaluation.envs.docking.perception import (
    DETECTOR_MAX_VIEW_DEG,
    Detections,
    drop_oblique,
    view_angle_deg,
)
from dockrl.evaluation.envs.docking.robot import Pose
from dockrl.evaluation.envs.docking.scenario import MARKERS, Marker
from dockrl.evaluation.envs.docking.world import DockWorld


class MarkerDetector:
    """ArUco detection of ``DICT_4X4_50`` markers with sub-pixel corner refinement."""

    def __init__(self, subpix: bool = True) -> None:
        params = cv2.aruco.DetectorParameters()
        if subpix:
            params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        self._detector = cv2.aruco.ArucoDetector(dictionary(), params)

    def detect(self, image: NDArray[np.uint8]) -> Detections:
        """id -> corners (4, 2) float64 of every marker found in an RGB or grey image.

        A marker id seen twice keeps its larger instance.
        """
        img = np.asarray(image)
        if img.dtype != np.uint8 or img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] != 3):
            msg = f"image: need uint8 (H, W) or (H, W, 3), got {img.dtype} {img.shape}"
            raise PerceptionError(msg)
        grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img
        corners, ids, _ = self._detector.detectMarkers(grey)
        out: Detections = {}
        if ids is None or len(ids) == 0:
            return out
        for c, i in zip(corners, np.asarray(ids).ravel(), strict=True):
            quad = np.asarray(c, dtype=np.float64).reshape(4, 2)
            key = int(i)
            if key not in out or _area(quad) > _area(out[key]):
                out[key] = quad
        return out


def _area(q: NDArray[np.float64]) -> float:
    x, y = q[:, 0], q[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1))))


class RenderedPerception:
    """Detections from rendered camera images (pybullet tiny renderer + ArUco).

    ArUco finds markers up to ~78° off their normal; markers seen more
    obliquely than the robot's detector allows (``max_view_deg``, 60°) are
    dropped, as in the analytic mode. ``last_image`` keeps the most recent
    frame, or None when no frame was needed.

    Work that cannot change the result is skipped (same detections, fewer
    frames): when no marker within ``max_view_deg`` projects into the image
    (all behind the camera or their quads entirely outside it) nothing could
    be detected and no frame is rendered; a repeated ``(pose, pan)`` (the
    backward head tracker holding still) reuses the last frame's detections.
    ``frames`` / ``skipped`` count both. ``markers``: the station's (its
    :class:`~dockrl.evaluation.envs.docking.scenario.StationGeometry`), drawn in
    the world and used for the view-angle limit.
    """

    def __init__(
        self,
        camera: CameraModel,
        scene: str = "plate",
        max_view_deg: float = DETECTOR_MAX_VIEW_DEG,
        markers: tuple[Marker, ...] = MARKERS,
    ) -> None:
        self.camera = camera
        self.max_view_deg = max_view_deg
        self.world = DockWorld(camera, markers=markers, scene=scene)
        self.detector = MarkerDetector()
        self.last_image: NDArray[np.uint8] | None = None
        self.frames = 0
        self.skipped = 0
        self._markers = markers
        self._corners = np.concatenate([m.corners() for m in markers])  # (4M, 3)
        self._last: tuple[tuple[float, float, float, float], Detections] | None = None

    def detect(self, pose: Pose, pan: float, rng: np.random.Generator | None) -> Detections:
        """Render the view from ``pose`` / ``pan`` and detect the markers (deterministic)."""
        key = (float(pose[0]), float(pose[1]), float(pose[2]), float(pan))
        if self._last is not None and self._last[0] == key:
            self.skipped += 1
            return {k: v.copy() for k, v in self._last[1].items()}
        if not self.could_see(pose, pan):
            self.skipped += 1
            self.last_image = None
            det: Detections = {}
        else:
            self.frames += 1
            self.last_image = self.world.render(pose, pan)
            det = drop_oblique(
                self.detector.detect(self.last_image),
                pose,
                self.camera,
                self.max_view_deg,
                self._markers,
            )
        self._last = (key, det)
        return {k: v.copy() for k, v in det.items()}

    def could_see(self, pose: Pose, pan: float) -> bool:
        """Whether any marker within ``max_view_deg`` projects (partly) into the image:
        in front of the camera and its quad's bounding box overlapping the frame."""
        cam = self.camera
        z = cam.to_camera(self._corners, pose, pan)[:, 2].reshape(-1, 4)
        px = cam.project(self._corners, pose, pan).reshape(-1, 4, 2)
        for k, m in enumerate(self._markers):
            if (z[k] <= cam.near).any() or view_angle_deg(pose, m, cam) > self.max_view_deg:
                continue
            lo, hi = px[k].min(axis=0), px[k].max(axis=0)
            if hi[0] >= 0 and hi[1] >= 0 and lo[0] <= cam.width - 1 and lo[1] <= cam.height - 1:
                return True
        return False

    def close(self) -> None:
        """Release the pybullet client."""
        self.world.close()

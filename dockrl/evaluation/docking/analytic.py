"""Analytic perception: pinhole projection of the marker corners plus a fitted noise model.

It stands in for rendering + ArUco detection in large sweeps (thousands of
episodes per second instead of ~80 frames/s). The model of the renderer and
detector (see docs/simulator.md for how it was fitted):

* a marker is detected when it is in front of the camera, all its corners
  lie at least ``margin_px`` inside the image, its apparent height is at
  least ``min_height_px`` (at 320 px width; scaled with the width) and the
  angle between its normal and the viewing ray is at most
  ``max_view_deg``;
* each detected corner gets Gaussian noise of σ ``corner_px`` (the
  rasterisation and corner-refinement error of the rendered pipeline).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dockrl.errors import EvaluationError
from dockrl.evaluation.docking.camera import CameraModel
from dockrl.evaluation.docking.perception import Detections
from dockrl.evaluation.docking.robot import Pose
from dockrl.evaluation.docking.scenario import MARKERS, Marker


@dataclass(frozen=True)
class AnalyticModel:
    """Detection limits and corner noise of the rendered pipeline (fitted)."""

    corner_px: float = 0.35
    min_height_px: float = 9.0
    margin_px: float = 1.0
    max_view_deg: float = 70.0

    def __post_init__(self) -> None:
        for name in ("corner_px", "min_height_px", "margin_px", "max_view_deg"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                msg = f"AnalyticModel: {name}: must be a finite number >= 0, got {value!r}"
                raise EvaluationError(msg)


class AnalyticPerception:
    """Detections by projecting the markers' corners (no pybullet, no OpenCV).

    >>> p = AnalyticPerception(CameraModel())
    >>> sorted(p.detect((0.40, 0.0, math.pi), 0.0, None))
    [0, 1, 2]
    >>> sorted(p.detect((0.40, 0.0, 0.0), 0.0, None))  # facing away
    []
    """

    def __init__(
        self,
        camera: CameraModel,
        model: AnalyticModel | None = None,
        markers: tuple[Marker, ...] = MARKERS,
    ) -> None:
        self.camera = camera
        self.model = model or AnalyticModel()
        self.markers = markers
        self._corners = [m.corners() for m in markers]

    def visible(self, pose: Pose, pan: float) -> Detections:
        """Noise-free corners of the markers the detector would find."""
        cam = self.camera
        model = self.model
        scale = cam.width / 320.0
        heading = pose[2] + pan
        eye = cam.eye(pose)
        out: Detections = {}
        for marker, corners in zip(self.markers, self._corners, strict=True):
            ray = marker.centre - eye
            if ray[0] >= 0:  # behind the panel plane (x = 0, facing +x)
                continue
            # viewing angle between the marker normal (+x) and the ray to the camera
            view = math.degrees(math.acos(min(1.0, -ray[0] / float(np.linalg.norm(ray)))))
            if view > model.max_view_deg:
                continue
            if math.cos(heading) * ray[0] + math.sin(heading) * ray[1] <= cam.near:
                continue
            px = cam.project(corners, pose, pan)
            if not np.all(np.isfinite(px)):
                continue
            m = model.margin_px
            if (
                px[:, 0].min() < m
                or px[:, 1].min() < m
                or px[:, 0].max() > cam.width - 1 - m
                or px[:, 1].max() > cam.height - 1 - m
            ):
                continue
            height = 0.5 * (np.linalg.norm(px[3] - px[0]) + np.linalg.norm(px[2] - px[1]))
            if height < model.min_height_px * scale:
                continue
            out[marker.marker_id] = px
        return out

    def detect(self, pose: Pose, pan: float, rng: np.random.Generator | None) -> Detections:
        """Visible markers' corners with the fitted corner noise (none without ``rng``)."""
        det = self.visible(pose, pan)
        sigma = self.model.corner_px * self.camera.width / 320.0
        if rng is None or sigma == 0:
            return det
        return {k: v + sigma * rng.standard_normal(v.shape) for k, v in det.items()}

"""Analytic perception: pinhole projection of the marker corners plus a fitted noise model.

It stands in for rendering + ArUco detection in large sweeps (thousands of
episodes per second instead of ~80 frames/s). The model of the renderer and
detector (see docs/simulator.md for how it was fitted):

* a marker can be detected when it is in front of the camera, all its
  corners lie at least ``margin_frac`` × its apparent height inside the
  image (the quiet zone must be visible) and the angle between its normal
  and the viewing ray is at most ``max_view_deg``;
* its smaller apparent side (width or height, px at 320 px image width;
  scaled with the width) decides: below ``min_side_px`` never detected, at
  or above ``sure_side_px`` always, in between with probability
  ``p_marginal`` (without a random generator: when at least half-way);
* each detected corner gets Gaussian noise of σ ``corner_px`` (the
  rasterisation and corner-refinement error of the rendered pipeline).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from dockrl.errors import EvaluationError
from dockrl.evaluation.docking.camera import CameraModel
from dockrl.evaluation.docking.perception import Detections
from dockrl.evaluation.docking.robot import Pose
from dockrl.evaluation.docking.scenario import MARKERS, Marker


@dataclass(frozen=True)
class AnalyticModel:
    """Detection limits and corner noise of the rendered pipeline (fitted)."""

    corner_px: float = 0.5
    min_side_px: float = 5.0
    sure_side_px: float = 12.0
    p_marginal: float = 0.45
    margin_frac: float = 0.05
    max_view_deg: float = 80.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value) or value < 0:
                msg = f"AnalyticModel: {f.name}: must be a finite number >= 0, got {value!r}"
                raise EvaluationError(msg)
        if self.p_marginal > 1:
            msg = f"AnalyticModel: p_marginal: must be <= 1, got {self.p_marginal}"
            raise EvaluationError(msg)
        if self.sure_side_px < self.min_side_px:
            msg = (
                f"AnalyticModel: sure_side_px: must be >= min_side_px ({self.min_side_px}), "
                f"got {self.sure_side_px}"
            )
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

    def visible(self, pose: Pose, pan: float, rng: np.random.Generator | None = None) -> Detections:
        """Noise-free corners of the markers the detector finds (marginal ones by ``rng``)."""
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
            height = 0.5 * (np.linalg.norm(px[3] - px[0]) + np.linalg.norm(px[2] - px[1]))
            width = 0.5 * (np.linalg.norm(px[1] - px[0]) + np.linalg.norm(px[2] - px[3]))
            m = model.margin_frac * height
            if (
                px[:, 0].min() < m
                or px[:, 1].min() < m
                or px[:, 0].max() > cam.width - 1 - m
                or px[:, 1].max() > cam.height - 1 - m
            ):
                continue
            side = min(height, width) / scale
            if side < model.min_side_px:
                continue
            if side < model.sure_side_px:
                if rng is None:
                    if side < 0.5 * (model.min_side_px + model.sure_side_px):
                        continue
                elif rng.random() >= model.p_marginal:
                    continue
            out[marker.marker_id] = px
        return out

    def detect(self, pose: Pose, pan: float, rng: np.random.Generator | None) -> Detections:
        """Visible markers' corners with the fitted corner noise (none without ``rng``)."""
        det = self.visible(pose, pan, rng)
        sigma = self.model.corner_px * self.camera.width / 320.0
        if rng is None or sigma == 0:
            return det
        return {k: v + sigma * rng.standard_normal(v.shape) for k, v in det.items()}

"""Analytic perception: pinhole projection of the marker corners plus a fitted noise model.

It stands in for rendering + ArUco detection in large sweeps (thousands of
episodes per second instead of ~80 frames/s). The model of the renderer and
detector (see docs/simulator.md for how it was fitted):

* a marker can be detected when it is in front of the camera, all its
  corners lie at least ``margin_frac`` × its apparent height inside the
  image (the quiet zone must be visible) and the angle between its normal
  and the viewing ray is at most ``max_view_deg`` -- the robot's detector's
  limit (60°, :data:`~dockrl.evaluation.envs.docking.perception.DETECTOR_MAX_VIEW_DEG`;
  the rendered ArUco pipeline alone reaches ~78°, so the rendered mode is
  capped at the same angle);
* its smaller apparent side (width or height, px at 320 px image width;
  scaled with the width) decides: below ``min_side_px`` never detected, at
  or above ``sure_side_px`` always, in between with probability
  ``p_marginal`` (without a random generator: when at least half-way);
* the renderer draws the marker quads ``face_offset_m`` (1 mm,
  :data:`~dockrl.evaluation.envs.docking.scenario.MARKER_FACE_OFFSET_M`) in
  front of the panel face, so the corners are projected from that plane
  (issue 22's third round; from the face itself the markers' heights came out
  ~0.6 % small near the contacts, which the second round absorbed into a snap
  threshold growing with the height);
* the renderer draws hard edges (no anti-aliasing) and the detector's
  sub-pixel refinement settles on the pixel-row boundaries, so each corner's
  *row* snaps to the grid (``row_snap``, issue 22's second round): a top
  corner at row v goes to ``ceil(v - t) - 1 + f``, a bottom one to
  ``floor(v + t) + 1 - f``, with the threshold ``t = snap_threshold_px[0] +
  snap_threshold_px[1] h`` (h the quad's height; 0 once projected from the
  quads' plane: the boundary itself) and the inset ``f = 0.5 + 0.58 / (2w + 1)``,
  the window ``w = round(0.3 * side / 6)`` in 1..5 (side the quad's mean side, px)
  -- f = 0.69 below ~30 px, 0.61 to ~50 px, 0.58 to ~70 px. The small markers
  sit at camera height, symmetric about the centre row, so their heights are
  a staircase in 2 px steps of the projected height, a fixed function of the
  distance (and both markers snap alike at frontal views): the rendered
  marker distance's error is that staircase, not a random draw. Along backward
  rollouts the model's corner rows fall on the renderer's pixel row at 98.4 %
  of the corners (a threshold fitted from the panel face: 97.6 %), and the
  height error has RMS < 0.1 px from the start range to the contacts
  (``bench/row_snap.py``, figures in docs/simulator.md);
* the columns' remaining error is aliasing: σ ≈ ``aliasing_px`` per corner
  (u only under ``row_snap``), a *fixed function of the pose* (the same pose
  renders the same image) that is uncorrelated between the poses of
  consecutive steps. The model draws it from a generator seeded by the pose,
  the pan and the marker id: the same at a repeated pose (a failed step that
  stood still), independent between steps, deterministic (``visible``
  includes it); alpha (the markers' midpoint) hardly feels it;
* ``size_bias_px`` (default none; :data:`SIZE_BIAS_MODEL`, issue 22's first
  round, modelled the staircase's mean instead): each detected quad scaled
  about its centre so that its apparent height changes by ``size_bias_px[0]
  + size_bias_px[1] * h`` px (h at 320 px width), clipped to
  ``size_bias_clip_px``;
* ``corner_px`` (default 0): optional extra Gaussian noise per corner and
  frame. The real robot's frame-to-frame noise is
  :class:`~dockrl.evaluation.envs.docking.perception.PerceptionNoise`, which
  both modes carry on top of their detections. (Until issue 22 the model was
  ``corner_px=0.5`` fresh per frame and no size bias; its first round had the
  size bias and random aliasing in rows and columns; see docs/simulator.md.)
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.perception import DETECTOR_MAX_VIEW_DEG, Detections
from dockrl.evaluation.envs.docking.robot import Pose
from dockrl.evaluation.envs.docking.scenario import MARKER_FACE_OFFSET_M, MARKERS, Marker


@dataclass(frozen=True)
class AnalyticModel:
    """Detection limits and corner noise of the rendered pipeline (fitted)."""

    corner_px: float = 0.0
    min_side_px: float = 5.0
    sure_side_px: float = 12.0
    p_marginal: float = 0.45
    margin_frac: float = 0.05
    max_view_deg: float = DETECTOR_MAX_VIEW_DEG
    #: apparent-height change (px at 320 px width) = ``[0] + [1] * h``
    size_bias_px: tuple[float, float] = (0.0, 0.0)
    #: clip of that change (px)
    size_bias_clip_px: tuple[float, float] = (-0.45, 0.15)
    #: σ (px at 320 px width) of the per-pose corner aliasing (columns only when
    #: ``row_snap``: the rows are the rasteriser's, below)
    aliasing_px: float = 0.45
    #: the rasteriser's rows: each corner's row snaps to the pixel grid (issue 22, below)
    row_snap: bool = True
    #: the plane (m in front of the panel face) the corners are projected from: the
    #: rendered world draws the marker quads there (issue 22's third round)
    face_offset_m: float = MARKER_FACE_OFFSET_M
    #: snap threshold (px beyond a row boundary) = ``[0] + [1] * h``, h the quad's height
    snap_threshold_px: tuple[float, float] = (0.0, 0.0)
    #: refined corner's inset past the boundary = ``0.5 + [1] / (2 w + 1)``, the window
    #: ``w = round([0] * side / 6)`` clipped to 1..5 (side: the quad's mean side, px)
    snap_inset: tuple[float, float] = (0.3, 0.58)

    def __post_init__(self) -> None:
        pairs = ("size_bias_px", "size_bias_clip_px", "snap_threshold_px", "snap_inset")
        for name in pairs:
            value = getattr(self, name)
            if len(value) != 2 or not all(math.isfinite(v) for v in value):
                msg = f"AnalyticModel: {name}: must be two finite numbers, got {value!r}"
                raise EvaluationError(msg)
        if self.size_bias_clip_px[0] > self.size_bias_clip_px[1]:
            msg = f"AnalyticModel: size_bias_clip_px: low > high in {self.size_bias_clip_px!r}"
            raise EvaluationError(msg)
        for f in fields(self):
            if f.name in pairs or f.name == "row_snap":
                continue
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


#: Pure geometry: no corner noise, no apparent-size bias (the envs' exact perception,
#: ``perception_noise=False`` without an ``analytic_model``).
EXACT_MODEL = AnalyticModel(
    corner_px=0.0, size_bias_px=(0.0, 0.0), aliasing_px=0.0, row_snap=False, face_offset_m=0.0
)
#: The surrogate of issue 22's first round: a mean apparent-size bias and random aliasing
#: in rows and columns, no row snapping (kept for the benches' and tests' comparisons).
SIZE_BIAS_MODEL = AnalyticModel(size_bias_px=(-0.62, 0.0148), row_snap=False, face_offset_m=0.0)
#: The surrogate before issue 22: 0.5 px fresh corner noise per frame, no size bias, no
#: aliasing, no row snapping (kept for the benches' and tests' comparisons).
OLD_MODEL = AnalyticModel(
    corner_px=0.5, size_bias_px=(0.0, 0.0), aliasing_px=0.0, row_snap=False, face_offset_m=0.0
)
#: Issue 22's second round: row snapping with a threshold growing with the height, the
#: corners projected from the panel face (kept for the benches' and tests' comparisons).
ROW_SNAP_MODEL = AnalyticModel(snap_threshold_px=(-0.035, 0.0037), face_offset_m=0.0)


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
        self._ids = [m.marker_id for m in markers]
        self._all_corners = np.concatenate([m.corners() for m in markers])  # (4M, 3)
        self._all_corners[:, 0] += self.model.face_offset_m
        self._centres = np.array([m.centre for m in markers])
        self._cos_max_view = math.cos(math.radians(self.model.max_view_deg))

    def visible(self, pose: Pose, pan: float, rng: np.random.Generator | None = None) -> Detections:
        """Noise-free corners of the markers the detector finds (marginal ones by ``rng``)."""
        cam = self.camera
        model = self.model
        eye = cam.eye(pose)
        heading = pose[2] + pan
        px = cam.project(self._all_corners, pose, pan).reshape(-1, 4, 2)
        rays = self._centres - eye  # (M, 3)
        norms = np.sqrt((rays * rays).sum(axis=1))
        # the panel faces +x: the camera must be in front, the view not too oblique
        cos_view = np.clip(-rays[:, 0] / norms, -1.0, 1.0)
        ahead = math.cos(heading) * rays[:, 0] + math.sin(heading) * rays[:, 1]
        ok = (rays[:, 0] < 0) & (cos_view >= self._cos_max_view) & (ahead > cam.near)
        ok &= np.isfinite(px).all(axis=(1, 2))
        edges = np.sqrt((np.diff(px[:, [0, 3, 1, 2, 0, 1, 3, 2]], axis=1)[:, ::2] ** 2).sum(axis=2))
        height = 0.5 * (edges[:, 0] + edges[:, 1])  # left, right vertical edges
        width = 0.5 * (edges[:, 2] + edges[:, 3])  # top, bottom edges
        margin = model.margin_frac * height
        with np.errstate(invalid="ignore"):
            ok &= (px[:, :, 0].min(axis=1) >= margin) & (px[:, :, 1].min(axis=1) >= margin)
            ok &= px[:, :, 0].max(axis=1) <= cam.width - 1 - margin
            ok &= px[:, :, 1].max(axis=1) <= cam.height - 1 - margin
            side = np.minimum(height, width) * (320.0 / cam.width)
            ok &= side >= model.min_side_px
        out: Detections = {}
        for k in np.flatnonzero(ok):
            if side[k] < model.sure_side_px:
                if rng is None:
                    if side[k] < 0.5 * (model.min_side_px + model.sure_side_px):
                        continue
                elif rng.random() >= model.p_marginal:
                    continue
            quad = self._biased(px[k], float(height[k]))
            if model.row_snap:
                quad = self._snapped(quad, float(height[k]), 0.5 * float(height[k] + width[k]))
            out[self._ids[k]] = self._aliased(quad, pose, pan, self._ids[k])
        return out

    def _snapped(
        self, quad: NDArray[np.float64], height: float, side: float
    ) -> NDArray[np.float64]:
        """``quad`` with its corners' rows where the rasteriser + refinement put them.

        The tiny renderer draws hard edges (no anti-aliasing): a marker's top edge
        lands on the first pixel row below it, its bottom edge on the last row above,
        and the sub-pixel refinement then places the corner a fixed inset past that
        row boundary (it depends on the refinement window, which grows with the
        marker). Top corners (0, 1) snap up to ``ceil(v - t) - 1 + f``, bottom ones
        (2, 3) to ``floor(v + t) + 1 - f``: the height becomes a staircase in the
        projected height (2 px steps for the small markers, which sit at camera
        height, symmetric about the centre row), not a random error.
        """
        t = self.model.snap_threshold_px[0] + self.model.snap_threshold_px[1] * height
        rel, gain = self.model.snap_inset
        w = min(5.0, max(1.0, math.floor(rel * side / 6.0 + 0.5)))
        f = 0.5 + gain / (2.0 * w + 1.0)
        out = quad.copy()
        out[:2, 1] = np.ceil(quad[:2, 1] - t) - 1.0 + f
        out[2:, 1] = np.floor(quad[2:, 1] + t) + 1.0 - f
        return out

    def _aliased(
        self, quad: NDArray[np.float64], pose: Pose, pan: float, marker_id: int
    ) -> NDArray[np.float64]:
        """``quad`` plus the renderer's per-pose aliasing (a function of the pose)."""
        sigma = self.model.aliasing_px * self.camera.width / 320.0
        if sigma == 0:
            return quad
        key = np.array([*pose, pan], dtype=np.float64).tobytes() + bytes([marker_id & 0xFF])
        seed = np.frombuffer(hashlib.blake2b(key, digest_size=16).digest(), dtype=np.uint32)
        offsets = np.random.default_rng(seed).standard_normal(quad.shape)
        if self.model.row_snap:
            offsets[:, 1] = 0.0  # the rows are the rasteriser's (``_snapped``)
        out: NDArray[np.float64] = quad + sigma * offsets
        return out

    def _biased(self, quad: NDArray[np.float64], height: float) -> NDArray[np.float64]:
        """``quad`` scaled about its centre by the renderer's apparent-size bias."""
        scale_px = 320.0 / self.camera.width
        c0, c1 = self.model.size_bias_px
        lo, hi = self.model.size_bias_clip_px
        dh = min(hi, max(lo, c0 + c1 * height * scale_px)) / scale_px
        if dh == 0 or height <= 0:
            return quad
        centre = quad.mean(axis=0)
        out: NDArray[np.float64] = centre + (quad - centre) * (1.0 + dh / height)
        return out

    def detect(self, pose: Pose, pan: float, rng: np.random.Generator | None) -> Detections:
        """Visible markers' corners with the fitted corner noise (none without ``rng``)."""
        det = self.visible(pose, pan, rng)
        sigma = self.model.corner_px * self.camera.width / 320.0
        if rng is None or sigma == 0:
            return det
        return {k: v + sigma * rng.standard_normal(v.shape) for k, v in det.items()}

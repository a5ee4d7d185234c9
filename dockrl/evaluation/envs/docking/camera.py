"""Pinhole camera at the robot's head: intrinsics and projection (pure numpy).

The camera sits above the pose point at ``height`` metres, its optical
axis horizontal along ``yaw + pan``. Pixel coordinates follow OpenCV: the
centre of the top-left pixel is (0, 0), u grows right, v grows down.
Square pixels; ``vfov_deg`` is the vertical field of view (pybullet's
convention). The default is the NAO's camera (47.64° vertical). The
principal point is "calibrated" against the pybullet tiny renderer: its
images put the optical axis half a pixel right of and above the ideal
centre ``((W - 1) / 2, (H - 1) / 2)`` (measured with ArUco corners; see
docs/simulator.md), hence ``pp_offset = (0.5, -0.5)``.

>>> cam = CameraModel(width=320, height=240)
>>> round(cam.focal_px, 2), round(math.degrees(cam.hfov), 1)
(271.82, 61.0)
>>> u, v = cam.project(np.array([[1.0, 0.0, 0.3]]), (0.0, 0.0, 0.0))[0]
>>> float(u), float(v)
(160.0, 119.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from dockrl.errors import EvaluationError

#: The NAO's camera field of view (vertical, degrees).
NAO_VFOV_DEG = 47.64


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics and mounting of the head camera."""

    width: int = 320
    height: int = 240
    vfov_deg: float = NAO_VFOV_DEG
    mount_height: float = 0.30
    near: float = 0.01
    far: float = 5.0
    pp_offset: tuple[float, float] = (0.5, -0.5)

    def __post_init__(self) -> None:
        if not (isinstance(self.width, int) and isinstance(self.height, int)):
            size = f"{self.width!r}x{self.height!r}"
            msg = f"CameraModel: render_size: width and height must be integers, got {size}"
            raise EvaluationError(msg)
        if not (16 <= self.width <= 4096 and 16 <= self.height <= 4096):
            size = f"{self.width}x{self.height}"
            msg = f"CameraModel: render_size: must be within 16..4096 pixels, got {size}"
            raise EvaluationError(msg)
        if not 1.0 < self.vfov_deg < 170.0:
            msg = f"CameraModel: vfov_deg: must be in (1, 170), got {self.vfov_deg}"
            raise EvaluationError(msg)

    @cached_property
    def focal_px(self) -> float:
        """Focal length in pixels (same for u and v)."""
        return (self.height / 2.0) / math.tan(math.radians(self.vfov_deg) / 2.0)

    @property
    def cx(self) -> float:
        """Principal point u (pixel-centre convention)."""
        return self.width / 2.0 - 0.5 + self.pp_offset[0]

    @property
    def cy(self) -> float:
        """Principal point v (pixel-centre convention)."""
        return self.height / 2.0 - 0.5 + self.pp_offset[1]

    @property
    def hfov(self) -> float:
        """Horizontal field of view (rad)."""
        return 2.0 * math.atan((self.width / 2.0) / self.focal_px)

    def eye(self, pose: tuple[float, float, float]) -> NDArray[np.float64]:
        """World position of the optical centre for a robot pose."""
        return np.array([pose[0], pose[1], self.mount_height])

    def to_camera(
        self, points: NDArray[np.float64], pose: tuple[float, float, float], pan: float = 0.0
    ) -> NDArray[np.float64]:
        """World points (N, 3) -> camera frame (N, 3) as (right, down, forward)."""
        heading = pose[2] + pan
        fwd = np.array([math.cos(heading), math.sin(heading), 0.0])
        right = np.array([math.sin(heading), -math.cos(heading), 0.0])
        down = np.array([0.0, 0.0, -1.0])
        rel = np.asarray(points, dtype=np.float64) - self.eye(pose)
        return np.stack([rel @ right, rel @ down, rel @ fwd], axis=-1)

    def project(
        self, points: NDArray[np.float64], pose: tuple[float, float, float], pan: float = 0.0
    ) -> NDArray[np.float64]:
        """World points (N, 3) -> pixels (N, 2); points behind the camera give NaN."""
        cam = self.to_camera(points, pose, pan)
        z = cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.cx + self.focal_px * cam[:, 0] / z
            v = self.cy + self.focal_px * cam[:, 1] / z
        out = np.stack([u, v], axis=-1)
        out[z <= self.near] = np.nan
        return out

    def bearing(self, u: float) -> float:
        """Horizontal angle (rad) of pixel column ``u`` from the optical axis, left positive.

        >>> CameraModel().bearing(160.0)
        0.0
        """
        return math.atan((self.cx - u) / self.focal_px)

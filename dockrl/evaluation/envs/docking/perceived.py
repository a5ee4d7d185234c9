"""The pose the robot perceives, reconstructed from its perceived docking state.

Data code for Fig. 8 (the blue perceived path of
:func:`dockrl.evaluation.plots.trajectory.trajectory_figure`); a task names its
function in :mod:`dockrl.evaluation.tasks.registry` (``Task.perceived_pose``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from dockrl.evaluation.envs.docking.scenario import MARKER_HALF_SPACING


def _pose_from_depths(
    dl_cm: float, dr_cm: float, alpha: float, pan: float, half_spacing: float
) -> list[float | None]:
    """Invert the pinhole model: the camera pose from the depths (along the
    optical axis) of the left / right small markers at ``(0, -h)`` / ``(0, +h)``,
    the image angle ``alpha`` of their midpoint and the head pan.

    The depth difference is the markers' offset projected on the optical
    axis, ``dl - dr = -2h sin(heading)``, which gives the camera heading
    (facing the panel, i.e. near pi); the mean depth and ``alpha`` give the
    range to the midpoint; the robot's yaw is the heading minus the pan.
    """
    dl, dr = dl_cm / 100.0, dr_cm / 100.0
    if not all(math.isfinite(v) for v in (dl, dr, alpha, pan)) or dl <= 0 or dr <= 0:
        return [None, None, None]
    ratio = max(-1.0, min(1.0, (dl - dr) / (2.0 * half_spacing)))
    heading = math.pi + math.asin(ratio)
    rho = 0.5 * (dl + dr) / max(math.cos(alpha), 0.2)
    x = -rho * math.cos(heading + alpha)
    y = -rho * math.sin(heading + alpha)
    yaw = heading - pan
    return [x, y, (yaw + math.pi) % (2.0 * math.pi) - math.pi]


def forward_perceived_pose(
    state: Sequence[float | None], half_spacing: float = MARKER_HALF_SPACING
) -> list[float | None]:
    """The pose the robot perceives from ``(d, phi, alpha)`` (forward docking; head fixed);
    ``half_spacing`` (m): half the small markers' spacing (the default station's).

    >>> [round(v, 3) + 0.0 for v in forward_perceived_pose([40.0, 0.0, 0.0])]
    [0.4, 0.0, -3.142]
    """
    d, phi, alpha = (math.nan if v is None else float(v) for v in state[:3])
    return _pose_from_depths(d + phi / 2, d - phi / 2, alpha, 0.0, float(half_spacing))


def backward_perceived_pose(
    state: Sequence[float | None], half_spacing: float = MARKER_HALF_SPACING
) -> list[float | None]:
    """The pose the robot perceives from ``(size_left, size_right, head_pan)``;
    None where a marker is absent (the head keeps the markers centred: alpha = 0).
    Relative to the markers' midpoint; ``half_spacing`` as in :func:`forward_perceived_pose`.

    >>> [round(v, 2) + 0.0 for v in backward_perceived_pose([30.0, 30.0, math.pi / 2])]
    [0.3, 0.0, 1.57]
    """
    sl, sr, pan = (math.nan if v is None else float(v) for v in state[:3])
    return _pose_from_depths(sl, sr, 0.0, pan, float(half_spacing))

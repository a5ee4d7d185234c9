"""Docking start poses described by the scenario's own start parameters.

:func:`start_workspace` / :func:`pose_to_start` / :func:`start_to_pose` /
:func:`poses_to_starts` describe a start by its distance to the markers, its
direction seen from them and its yaw offset from facing them, so a coarse grid
over them is a grid over the region where episodes start, and uniform sampling
matches the simulator's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.evaluation.envs.docking.robot import wrap_angle
from dockrl.pipeline.refine.failure_regions import Workspace


def start_workspace(scenario: Any) -> Workspace:
    """(distance m, direction rad, yaw offset rad) box of the scenario's random starts."""
    j = float(scenario.start_yaw_jitter)
    return Workspace(
        names=("distance", "direction", "yaw_offset"),
        low=(float(scenario.start_distance[0]), float(scenario.start_direction[0]), -j),
        high=(float(scenario.start_distance[1]), float(scenario.start_direction[1]), j),
    )


def _nominal_yaw(scenario: Any, direction: float) -> float:
    return float(scenario.nominal_yaw_at(direction))


def pose_to_start(scenario: Any, pose: Sequence[float]) -> tuple[float, float, float]:
    """A pose (x, y, yaw) as start parameters (distance, direction, yaw offset).

    >>> from dockrl.evaluation.envs.docking.scenario import FORWARD
    >>> [round(v, 6) for v in pose_to_start(FORWARD, (0.4, 0.0, math.pi - 0.1))]
    [0.4, 0.0, -0.1]
    """
    x, y, yaw = float(pose[0]), float(pose[1]), float(pose[2])
    direction = math.atan2(y, x)
    return (math.hypot(x, y), direction, wrap_angle(yaw - _nominal_yaw(scenario, direction)))


def start_to_pose(scenario: Any, start: Sequence[float]) -> tuple[float, float, float]:
    """Inverse of :func:`pose_to_start` (yaw wrapped to [-pi, pi)).

    >>> from dockrl.evaluation.envs.docking.scenario import BACKWARD
    >>> p = start_to_pose(BACKWARD, (0.4, 0.1, 0.05))
    >>> [round(v, 6) for v in pose_to_start(BACKWARD, p)]
    [0.4, 0.1, 0.05]
    """
    dist, direction, off = (float(v) for v in start)
    yaw = wrap_angle(_nominal_yaw(scenario, direction) + off)
    return (dist * math.cos(direction), dist * math.sin(direction), yaw)


def poses_to_starts(scenario: Any, poses: NDArray[np.floating]) -> NDArray[np.float64]:
    """Row-wise :func:`pose_to_start`, shape (n, 3)."""
    arr = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    rows = [pose_to_start(scenario, p.tolist()) for p in arr]
    return np.array(rows, dtype=np.float64).reshape(-1, 3)

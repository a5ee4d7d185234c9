"""The demonstrator of examples/pandareach: close the largest gap first.

``act`` is what ``dockrl teleop-sim --task task.toml`` calls after every step
(observation, info -> an action label of task.toml): one 5 cm move along the
axis where the goal is farthest from the gripper, towards the goal. A gap
under half a move is left alone unless it is the only one (the goal counts as
reached within 5 cm, so the last moves need not be exact).
"""

from __future__ import annotations

from typing import Any

import numpy as np

LABELS = (("XN", "XP"), ("YN", "YP"), ("ZN", "ZP"))


def act(observation: Any, info: dict[str, Any]) -> str:
    """The label of one move along the largest gap between goal and gripper."""
    gap = np.asarray(observation["desired_goal"], dtype=np.float64) - np.asarray(
        observation["achieved_goal"], dtype=np.float64
    )
    axis = int(np.argmax(np.abs(gap)))
    return LABELS[axis][int(gap[axis] > 0)]

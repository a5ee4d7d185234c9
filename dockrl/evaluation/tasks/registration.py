"""Gymnasium registration of dockrl's environments (idempotent, on import).

The environments are the tasks of :mod:`dockrl.evaluation.tasks.registry` (which
registers each task's gymnasium id when the task is registered).

>>> import gymnasium as gym
>>> import dockrl.evaluation.tasks.registration
>>> sorted(i for i in gym.registry if i.startswith("dockrl/"))
['dockrl/DockBackward-v0', 'dockrl/DockForward-v0', 'dockrl/GridWorld-v0']
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from dockrl.evaluation.tasks.registry import TASKS

#: gymnasium id -> entry point of the built-in tasks (the docking envs truncate by
#: their own max_steps).
ENVS: dict[str, Any] = {t.gym_id: t.entry_point for t in TASKS.values()}


def register_envs() -> list[str]:
    """Register every task's env not yet in gymnasium's registry; returns the new ids."""
    added = []
    for task in TASKS.values():
        if task.gym_id in gym.registry:
            continue
        gym.register(id=task.gym_id, entry_point=task.entry_point)
        added.append(task.gym_id)
    return added


register_envs()

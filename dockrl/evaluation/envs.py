"""Gymnasium registration of dockrl's environments (idempotent, on import).

>>> import gymnasium as gym
>>> import dockrl.evaluation.envs
>>> sorted(i for i in gym.registry if i.startswith("dockrl/"))
['dockrl/DockBackward-v0', 'dockrl/DockForward-v0', 'dockrl/GridWorld-v0']
"""

from __future__ import annotations

import gymnasium as gym

#: env id -> entry point (the docking envs truncate by their own max_steps)
ENVS: dict[str, str] = {
    "dockrl/GridWorld-v0": "dockrl.evaluation.gridworld:GridWorldEnv",
    "dockrl/DockForward-v0": "dockrl.evaluation.docking.envs:DockForwardEnv",
    "dockrl/DockBackward-v0": "dockrl.evaluation.docking.envs:DockBackwardEnv",
}


def register_envs() -> list[str]:
    """Register every dockrl env not yet in gymnasium's registry; returns the new ids."""
    added = []
    for env_id, entry_point in ENVS.items():
        if env_id in gym.registry:
            continue
        gym.register(id=env_id, entry_point=entry_point)
        added.append(env_id)
    return added


register_envs()

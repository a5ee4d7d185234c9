"""The demonstrator of examples/mountaincar: push the way the car already moves.

Pumping energy into the swing reaches the flag from every start in about
100-160 steps; ``act`` is what ``dockrl teleop-sim --task task.toml`` calls
after every step (observation, info -> an action label of task.toml).
"""

from __future__ import annotations

from typing import Any


def act(observation: Any, info: dict[str, Any]) -> str:
    """RIGHT while the car moves right (or stands), else LEFT."""
    velocity = float(observation[1])
    return "RIGHT" if velocity >= 0.0 else "LEFT"

"""The demonstrator of examples/cartpole: push toward where the pole is falling.

A linear rule on the pole's angle and angular velocity, with a small term that
brings the cart back to the centre; it holds the pole for the 500 steps from
the env's random starts. ``act`` is what ``dockrl teleop-sim --task task.toml``
calls after every step (observation, info -> an action label of task.toml).
"""

from __future__ import annotations

from typing import Any


def act(observation: Any, info: dict[str, Any]) -> str:
    """PUSH_RIGHT when the pole leans or swings right (after the cart term), else LEFT."""
    x, v, angle, omega = (float(o) for o in observation)
    push = angle + 0.5 * omega + 0.01 * x + 0.05 * v
    return "PUSH_RIGHT" if push > 0.0 else "PUSH_LEFT"

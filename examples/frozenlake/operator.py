"""The demonstrator of examples/frozenlake: one of the shortest safe paths to the goal.

The 4 x 4 map (S start, F frozen, H hole, G goal)::

    SFFF
    FHFH
    FFFH
    HFFG

``row_col`` is task.toml's state hook (the cell as row and column); ``act`` maps each cell to the move of a shortest path that avoids the holes
(with ``--operator-noise`` some moves are replaced, so demonstrations also
visit cells off the path and recover from them). It is what
``dockrl teleop-sim --task task.toml`` calls after every step.
"""

from __future__ import annotations

from typing import Any

#: cell -> move (row-major cells; holes and the goal never act)
MOVES = {
    0: "DOWN", 1: "RIGHT", 2: "DOWN", 3: "LEFT",
    4: "DOWN", 6: "DOWN",
    8: "RIGHT", 9: "DOWN", 10: "DOWN",
    13: "RIGHT", 14: "RIGHT",
}  # fmt: skip


def row_col(observation: Any) -> list[float]:
    """The state hook of task.toml: the cell index as (row, column)."""
    cell = int(observation)
    return [float(cell // 4), float(cell % 4)]


def act(observation: Any, info: dict[str, Any]) -> str:
    """The shortest-path move of the current cell."""
    return MOVES.get(int(observation), "DOWN")

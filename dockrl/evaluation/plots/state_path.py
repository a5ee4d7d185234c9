"""The state-space path of one evaluated episode of a task-file task.

Left: the first two state components against each other (the phase plot, a
dot per visited state, start and end marked); right: every component against
the step. Actions are not drawn (a generic task has no geometry to draw them in).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from dockrl.errors import EvaluationError


def state_path_figure(
    states: Sequence[Sequence[float | None]], names: Sequence[str], *, title: str = ""
) -> Figure:
    """The figure of ``states`` (one row per visited state, columns named ``names``)."""
    arr = np.array([[np.nan if v is None else v for v in row] for row in states], dtype=float)
    if arr.ndim != 2 or len(arr) == 0 or arr.shape[1] != len(names):
        msg = f"state path: states: expected rows of {len(names)} values, got shape {arr.shape}"
        raise EvaluationError(msg)
    fig = Figure(figsize=(9.6, 4.2), dpi=110)
    phase = fig.add_subplot(1, 2, 1)
    if arr.shape[1] >= 2:
        phase.plot(arr[:, 0], arr[:, 1], "-", color="tab:red", lw=1.0, alpha=0.8)
        phase.plot(arr[:, 0], arr[:, 1], ".", color="tab:red", ms=3)
        phase.plot(arr[0, 0], arr[0, 1], "o", color="black", label="start")
        phase.plot(arr[-1, 0], arr[-1, 1], "s", color="black", label="end")
        phase.set_xlabel(names[0])
        phase.set_ylabel(names[1])
        phase.legend(loc="best", fontsize=8)
    else:
        phase.plot(np.arange(len(arr)), arr[:, 0], "-", color="tab:red")
        phase.set_xlabel("step")
        phase.set_ylabel(names[0])
    steps = fig.add_subplot(1, 2, 2)
    for j, name in enumerate(names):
        steps.plot(np.arange(len(arr)), arr[:, j], "-", lw=1.0, label=name)
    steps.set_xlabel("step")
    steps.legend(loc="best", fontsize=8)
    fig.suptitle(title or "state-space path", fontsize=9)
    return fig

"""Tests of the Fig. 8 trajectory plot."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from matplotlib.patches import Circle, Polygon
from matplotlib.text import Text

from dockrl.errors import EvaluationError
from dockrl.evaluation.plots.trajectory import (
    PERCEIVED_COLOUR,
    TRUE_COLOUR,
    head_outline,
    save_trajectory_plot,
    trajectory_figure,
)

TRUE = [[0.40, 0.02, math.pi], [0.375, 0.02, math.pi], [0.375, 0.0, math.pi], [0.35, 0.0, math.pi]]
PERC = [[0.41, 0.03, 3.1], [0.37, 0.01, 3.0], [None, None, None], [0.35, 0.0, math.pi]]
ACTIONS = ["F", "R", "F"]


def _texts(fig: object) -> list[str]:
    ax = fig.axes[0]  # type: ignore[attr-defined]
    return [t.get_text() for t in ax.texts if isinstance(t, Text)]


def test_heads_letters_and_colours() -> None:
    fig = trajectory_figure(TRUE, PERC, ACTIONS, title="ep 0")
    ax = fig.axes[0]
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    # 4 true heads + 3 perceived (one perceived pose is absent)
    assert len(circles) == 7
    edge = [tuple(np.round(c.get_edgecolor()[:3], 3)) for c in circles]
    from matplotlib.colors import to_rgb

    assert edge.count(tuple(np.round(to_rgb(TRUE_COLOUR), 3))) == 4
    assert edge.count(tuple(np.round(to_rgb(PERCEIVED_COLOUR), 3))) == 3
    noses = [p for p in ax.patches if isinstance(p, Polygon)]
    assert len(noses) == 7
    texts = _texts(fig)
    # letters: true F R F ·, perceived F R (absent) ·; numbers 1..4 on the true path
    assert texts.count("F") == 3 and texts.count("R") == 2 and texts.count("·") == 2
    assert {"1", "2", "3", "4"} <= set(texts)
    assert ax.get_title() == "ep 0"
    # drawn in centimetres
    xs = [c.center[0] for c in circles]
    assert max(xs) == pytest.approx(41.0)


def test_nose_points_along_heading() -> None:
    centre, tip, _, _ = head_outline(1.0, 2.0, math.pi / 2, 1.0)
    assert tip[0] == pytest.approx(1.0) and tip[1] == pytest.approx(3.6)
    assert centre.tolist() == [1.0, 2.0]


def test_grid_world_cells_without_perceived() -> None:
    fig = trajectory_figure([[3, 4], [3, 5], [4, 5]], None, ["U", "R"], grid=True)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "x (cell)"
    assert not [p for p in ax.patches if isinstance(p, Polygon)]  # no heading in a grid
    assert len([p for p in ax.patches if isinstance(p, Circle)]) == 3


def test_max_poses_truncates() -> None:
    fig = trajectory_figure(TRUE, PERC, ACTIONS, max_poses=2)
    circles = [p for p in fig.axes[0].patches if isinstance(p, Circle)]
    assert len(circles) == 4


def test_save_png(tmp_path: Path) -> None:
    path = save_trajectory_plot(trajectory_figure(TRUE, PERC, ACTIONS), tmp_path / "a" / "e.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_errors(tmp_path: Path) -> None:
    with pytest.raises(EvaluationError, match=r"trajectory: true_poses: expected rows"):
        trajectory_figure([[1.0]], None, [])
    with pytest.raises(EvaluationError, match=r"trajectory: true_poses: empty"):
        trajectory_figure(np.zeros((0, 3)).tolist(), None, [])
    with pytest.raises(EvaluationError, match=r"trajectory: actions: 5 actions for 4 poses"):
        trajectory_figure(TRUE, None, ["F"] * 5)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(EvaluationError, match=r"file/e.png: cannot write plot"):
        save_trajectory_plot(trajectory_figure(TRUE, None, ACTIONS), blocker / "e.png")

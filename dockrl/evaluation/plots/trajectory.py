"""The paper's Fig. 8: perceived vs true path of one episode, top view.

Each visited pose is drawn as a head-like marker (a disc with a nose pointing
along the heading) holding the letter of the action selected there
(F B L R TL TR); the true poses in red (the paper's ceiling camera), the
perceived poses in blue, numbered in order. Poses are ``(x, y, yaw)`` in
metres (drawn in cm) for docking, or grid cells ``(x, y)`` for the grid world
(drawn as cells; perceived = true there).

The functions return a matplotlib ``Figure`` (Agg, nothing shown) or save
a PNG; the caller picks the path.

>>> head_outline(0.0, 0.0, 0.0, 1.0)[0].shape
(2,)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon
from numpy.typing import NDArray

from dockrl.errors import EvaluationError

TRUE_COLOUR = "tab:red"
PERCEIVED_COLOUR = "tab:blue"


def head_outline(x: float, y: float, yaw: float, r: float) -> tuple[NDArray[np.float64], ...]:
    """Centre and the three corners of the nose triangle of a head at a pose."""
    c, s = math.cos(yaw), math.sin(yaw)
    tip = np.array([x + 1.6 * r * c, y + 1.6 * r * s])
    left = np.array([x + 0.8 * r * math.cos(yaw + 0.6), y + 0.8 * r * math.sin(yaw + 0.6)])
    right = np.array([x + 0.8 * r * math.cos(yaw - 0.6), y + 0.8 * r * math.sin(yaw - 0.6)])
    return np.array([x, y]), tip, left, right


def _poses(rows: Sequence[Sequence[float | None]], field: str) -> NDArray[np.float64]:
    arr = np.array(
        [[math.nan if v is None else float(v) for v in row] for row in rows], dtype=np.float64
    )
    if arr.ndim != 2 or arr.shape[1] not in (2, 3):
        msg = f"trajectory: {field}: expected rows of (x, y) or (x, y, yaw), got shape {arr.shape}"
        raise EvaluationError(msg)
    if arr.shape[1] == 2:
        arr = np.concatenate([arr, np.full((len(arr), 1), math.nan)], axis=1)
    return arr


def _draw_path(
    ax: Any,
    poses: NDArray[np.float64],
    actions: Sequence[str],
    *,
    colour: str,
    label: str,
    radius: float,
    scale: float,
    numbers: bool,
) -> None:
    pts = poses[:, :2] * scale
    ok: NDArray[np.bool_] = np.asarray(np.isfinite(pts).all(axis=1), dtype=bool)
    ax.plot(pts[ok, 0], pts[ok, 1], "-", color=colour, lw=1.2, alpha=0.7, label=label)
    for i, (p, yaw) in enumerate(zip(pts, poses[:, 2], strict=True)):
        if not ok[i]:
            continue
        ax.add_patch(Circle((p[0], p[1]), radius, fc="white", ec=colour, lw=1.3, zorder=3))
        if math.isfinite(yaw):
            _, tip, left, right = head_outline(p[0], p[1], float(yaw), radius)
            ax.add_patch(Polygon([left, tip, right], closed=True, fc=colour, ec=colour, zorder=2))
        letter = actions[i] if i < len(actions) else "·"
        ax.text(p[0], p[1], letter, ha="center", va="center", fontsize=7, color=colour, zorder=4)
        if numbers:
            ax.text(
                p[0] + 1.1 * radius,
                p[1] + 1.1 * radius,
                str(i + 1),
                fontsize=6,
                color="0.3",
                zorder=4,
            )


def trajectory_figure(
    true_poses: Sequence[Sequence[float | None]],
    perceived_poses: Sequence[Sequence[float | None]] | None,
    actions: Sequence[str],
    *,
    title: str = "",
    landmarks: Sequence[Sequence[float]] = (),
    grid: bool = False,
    max_poses: int | None = None,
) -> Figure:
    """Fig. 8 for one episode.

    ``true_poses`` / ``perceived_poses``: one row per visited state (the
    perceived ones may hold None/NaN where nothing was perceived);
    ``actions[i]`` is the action selected at pose *i* (the last pose has
    none). ``grid=True`` draws cells (grid world) instead of centimetres.
    ``landmarks`` are (x, y) points (m) drawn as black squares.
    ``max_poses`` keeps only the first poses (the paper shows 7 actions).
    """
    if len(true_poses) == 0:
        msg = "trajectory: true_poses: empty trajectory"
        raise EvaluationError(msg)
    true = _poses(true_poses, "true_poses")
    perceived = _poses(perceived_poses, "perceived_poses") if perceived_poses else None
    if len(actions) > len(true):
        msg = f"trajectory: actions: {len(actions)} actions for {len(true)} poses"
        raise EvaluationError(msg)
    if max_poses is not None:
        true = true[:max_poses]
        perceived = perceived[:max_poses] if perceived is not None else None
    scale = 1.0 if grid else 100.0
    pts = true[:, :2] * scale
    if perceived is not None:
        pts = np.concatenate([pts, perceived[:, :2] * scale])
    finite = pts[np.isfinite(pts).all(axis=1)]
    span = float(np.ptp(finite, axis=0).max()) if len(finite) > 1 else 1.0
    radius = 0.4 if grid else max(0.6, 0.04 * span)

    fig = Figure(figsize=(6.4, 5.2), dpi=110)
    ax = fig.add_subplot(1, 1, 1)
    if perceived is not None and not grid:
        _draw_path(
            ax,
            perceived,
            actions,
            colour=PERCEIVED_COLOUR,
            label="perceived",
            radius=radius,
            scale=scale,
            numbers=False,
        )
    _draw_path(
        ax,
        true,
        actions,
        colour=TRUE_COLOUR,
        label="true",
        radius=radius,
        scale=scale,
        numbers=True,
    )
    for lm in landmarks:
        ax.plot(lm[0] * scale, lm[1] * scale, "s", color="black", ms=6)
    if grid:
        ax.set_xticks(np.arange(math.floor(finite[:, 0].min()) - 1, finite[:, 0].max() + 2))
        ax.set_yticks(np.arange(math.floor(finite[:, 1].min()) - 1, finite[:, 1].max() + 2))
        ax.grid(True, color="0.85")
        ax.set_xlabel("x (cell)")
        ax.set_ylabel("y (cell)")
    else:
        ax.set_xlabel("x (cm)")
        ax.set_ylabel("y (cm)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or "trajectory (red: true, blue: perceived)", fontsize=9)
    return fig


def save_trajectory_plot(fig: Figure, path: str | Path) -> Path:
    """Save a figure as PNG; an unwritable path raises :class:`EvaluationError`."""
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(target, format="png")
    except OSError as err:
        msg = f"{target}: cannot write plot: {err.strerror}"
        raise EvaluationError(msg) from err
    return target

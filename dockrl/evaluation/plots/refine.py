"""Plots of the refinement loop: success per arm (vs iteration, vs demonstrations
added), failure starts, take-over poses.

Both return a plain matplotlib ``Figure`` (no pyplot: the caller's backend is
left as it is); the caller turns it into a report figure
(:meth:`dockrl.evaluation.report.Figure.from_matplotlib`).
The ``title`` should name the dataset revisions and policies the data came
from, so the PNG itself says how to rebuild it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from numpy.typing import NDArray

from dockrl.errors import ReportError
from dockrl.evaluation.plots import fit_title

#: outcome -> (colour, marker) of the failure-start scatter.
OUTCOME_STYLE: dict[str, tuple[str, str]] = {
    "success": ("tab:green", "o"),
    "false_positive": ("tab:orange", "s"),
    "aborted": ("tab:red", "x"),
}


@dataclass(frozen=True)
class ArmPoint:
    """One evaluation of one arm: iteration, success rate and its 95% interval."""

    iteration: int
    rate: float
    low: float
    high: float
    demos: int = 0


def success_vs_iteration(
    arms: Mapping[str, Sequence[ArmPoint]], *, title: str, target: float | None = None
) -> Any:
    """Success rate with Wilson 95% bands per arm over the iterations."""
    return _success_curves(
        arms,
        title=title,
        target=target,
        x_of=lambda p: p.iteration,
        dodge=0.04,
        xlabel="iteration",
    )


def _success_curves(
    arms: Mapping[str, Sequence[ArmPoint]],
    *,
    title: str,
    target: float | None,
    x_of: Callable[[ArmPoint], float],
    dodge: float,
    xlabel: str,
) -> Any:
    """Success per arm against ``x_of(point)`` with Wilson 95% bars; arms dodged by
    ``dodge`` x-units so their bars do not hide each other."""
    if not arms or not any(arms.values()):
        msg = "success plot: arms: need at least one evaluated iteration"
        raise ReportError(msg)
    fig = Figure(figsize=(6.4, 4.0))
    ax = fig.subplots()
    offsets = dodge * (np.arange(len(arms)) - (len(arms) - 1) / 2)
    for (name, points), dx in zip(arms.items(), offsets, strict=True):
        if not points:
            continue
        x = np.array([x_of(p) for p in points], dtype=np.float64) + dx
        rate = np.array([p.rate for p in points])
        err = np.array([[p.rate - p.low for p in points], [p.high - p.rate for p in points]])
        err = np.maximum(err, 0.0)  # rounding can put a Wilson bound a hair past the rate
        ax.errorbar(x, rate, yerr=err, marker="o", capsize=4, label=name)
    if target is not None:
        ax.axhline(target, color="grey", linestyle="--", linewidth=1, label=f"target {target:g}")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success rate (95% Wilson interval)")
    ax.set_ylim(-0.02, 1.02)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.legend(loc="best", fontsize=8)
    ax.set_title(fit_title(fig, title, fontsize=8, axes_fraction=0.95), fontsize=8)
    fig.tight_layout()
    return fig


def failure_starts(
    starts: NDArray[np.floating],
    outcomes: Sequence[str],
    *,
    names: Sequence[str],
    bounds: tuple[Sequence[float], Sequence[float]] | None = None,
    cells: Sequence[int] | None = None,
    requested: NDArray[np.floating] | None = None,
    title: str,
) -> Any:
    """Scatter of evaluation start poses (first two components) by outcome.

    ``requested`` (optional) marks the starts the loop asked demonstrations
    for; ``bounds`` and ``cells`` draw the coarse failure grid.
    """
    pts = np.asarray(starts, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] < 2 or len(pts) != len(outcomes):
        msg = (
            f"failure plot: starts: need (n, >=2) with one outcome each, got {pts.shape} "
            f"and {len(outcomes)} outcomes"
        )
        raise ReportError(msg)
    fig = Figure(figsize=(5.6, 4.6))
    ax = fig.subplots()
    labels = np.asarray(outcomes)
    for outcome, (colour, marker) in OUTCOME_STYLE.items():
        sel = labels == outcome
        if sel.any():
            ax.scatter(pts[sel, 0], pts[sel, 1], c=colour, marker=marker, label=outcome, s=22)
    if requested is not None and len(requested):
        req = np.asarray(requested, dtype=np.float64)
        ax.scatter(
            req[:, 0],
            req[:, 1],
            facecolors="none",
            edgecolors="tab:blue",
            marker="D",
            s=40,
            label="requested demo",
        )
    if bounds is not None:
        lo, hi = bounds
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        if cells is not None:
            for x in np.linspace(lo[0], hi[0], int(cells[0]) + 1):
                ax.axvline(x, color="#ddd", linewidth=0.6, zorder=0)
            for y in np.linspace(lo[1], hi[1], int(cells[1]) + 1):
                ax.axhline(y, color="#ddd", linewidth=0.6, zorder=0)
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])
    ax.legend(loc="best", fontsize=7)
    ax.set_title(fit_title(fig, title, fontsize=8, axes_fraction=0.95), fontsize=8)
    fig.tight_layout()
    return fig


def success_vs_demos(
    arms: Mapping[str, Sequence[ArmPoint]], *, title: str, target: float | None = None
) -> Any:
    """Success rate with Wilson 95% bars per arm against the demonstrations added."""
    spread = max((p.demos for pts in arms.values() for p in pts), default=0) or 1
    return _success_curves(
        arms,
        title=title,
        target=target,
        x_of=lambda p: p.demos,
        dodge=0.008 * spread,
        xlabel="demonstrations added",
    )


def pose_map(
    groups: Mapping[str, NDArray[np.floating]],
    *,
    title: str,
    landmarks: Sequence[Sequence[float]] = (),
    background: NDArray[np.floating] | None = None,
) -> Any:
    """Top view of poses ``(x, y, yaw)`` (m, rad) as arrows (``(x, y)``: dots),
    one colour per group.

    ``background`` (optional, e.g. the evaluation starts) is drawn as grey
    dots; ``landmarks`` (x, y) as black squares. Drawn in centimetres.
    """
    if not groups or not any(len(g) for g in groups.values()):
        msg = "pose map: groups: need at least one pose"
        raise ReportError(msg)
    fig = Figure(figsize=(5.6, 4.6))
    ax = fig.subplots()
    if background is not None and len(background):
        bg = np.asarray(background, dtype=np.float64) * 100.0
        ax.scatter(bg[:, 0], bg[:, 1], s=6, c="#bbb", label="evaluation starts", zorder=1)
    for j, (name, poses) in enumerate(groups.items()):
        p = np.asarray(poses, dtype=np.float64)
        if not len(p):
            continue
        if p.ndim != 2 or p.shape[1] < 2:
            msg = f"pose map: {name}: need (n, 2) or (n, 3) poses, got {p.shape}"
            raise ReportError(msg)
        if p.shape[1] == 2:  # no heading: dots
            ax.scatter(p[:, 0] * 100.0, p[:, 1] * 100.0, s=24, color=f"C{j % 10}", label=name)
            continue
        u, v = np.cos(p[:, 2]), np.sin(p[:, 2])
        ax.quiver(
            p[:, 0] * 100.0,
            p[:, 1] * 100.0,
            u,
            v,
            angles="xy",
            scale=25,
            width=0.006,
            label=name,
            color=f"C{j % 10}",
            zorder=3,
        )
    for lm in landmarks:
        ax.plot(lm[0] * 100.0, lm[1] * 100.0, "s", color="black", ms=6)
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("y (cm)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=7)
    ax.set_title(fit_title(fig, title, fontsize=8, axes_fraction=0.95), fontsize=8)
    fig.tight_layout()
    return fig

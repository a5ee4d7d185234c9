"""Plots of the refinement loop: success vs iteration per arm, failure starts.

Both return a matplotlib ``Figure`` (Agg backend, nothing shown); the caller
turns it into a report figure (:meth:`dockrl.evaluation.report.Figure.from_matplotlib`).
The ``title`` should name the dataset revisions and policies the data came
from, so the PNG itself says how to rebuild it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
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
    if not arms or not any(arms.values()):
        msg = "success plot: arms: need at least one evaluated iteration"
        raise ReportError(msg)
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    dodge = 0.04 * (np.arange(len(arms)) - (len(arms) - 1) / 2)
    for (name, points), dx in zip(arms.items(), dodge, strict=True):
        if not points:
            continue
        it = np.array([p.iteration for p in points]) + dx
        rate = np.array([p.rate for p in points])
        err = np.array([[p.rate - p.low for p in points], [p.high - p.rate for p in points]])
        err = np.maximum(err, 0.0)  # rounding can put a Wilson bound a hair past the rate
        ax.errorbar(it, rate, yerr=err, marker="o", capsize=4, label=name)
    if target is not None:
        ax.axhline(target, color="grey", linestyle="--", linewidth=1, label=f"target {target:g}")
    ax.set_xlabel("iteration")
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
    fig, ax = plt.subplots(figsize=(5.6, 4.6))
    labels = np.asarray(outcomes)
    for outcome, (colour, marker) in OUTCOME_STYLE.items():
        sel = labels == outcome
        if sel.any():
            ax.scatter(pts[sel, 0], pts[sel, 1], c=colour, marker=marker, label=outcome, s=22)
    if requested is not None and len(requested):
        req = np.asarray(requested, dtype=np.float64)
        ax.scatter(
            req[:, 0], req[:, 1], facecolors="none", edgecolors="tab:blue", marker="D", s=40,
            label="requested demo",
        )  # fmt: skip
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

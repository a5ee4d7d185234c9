"""State-space coverage figures and PNG, drawn from visit counts.

The counts and the summary are data code, in :mod:`dockrl.evaluation.visits`
(re-exported here); these are pure functions of a visit-count array shaped like
the discretizer (``counts.shape == discretizer.shape``) so the ``coverage``
stage and the refine report draw the same picture. The figure has one histogram per
variable (frames per bin, the absent value labelled) and one heat map per
pair of variables (visits summed over the other variables; unvisited cells
white).

>>> from dockrl.datasets.spec.discretizer import Discretizer
>>> disc = Discretizer.integer_grid({"x": (0, 4), "y": (0, 4)})
>>> counts = coverage_counts(np.array([0, 0, 6, 24]), disc)
>>> int(counts.sum()), int((counts > 0).sum())
(4, 3)
>>> coverage_summary(counts, disc)["fraction_visited"]
0.12
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from dockrl.datasets.spec.discretizer import Discretizer
from dockrl.evaluation.visits import _check, _marginal, coverage_counts, coverage_summary

__all__ = ["coverage_counts", "coverage_figure", "coverage_summary", "save_coverage_png"]


def _tick_labels(discretizer: Discretizer, j: int) -> list[str]:
    var = discretizer.variables[j]
    centres = (np.asarray(var.edges[:-1]) + np.asarray(var.edges[1:])) / 2.0
    labels = [f"{c:.3g}" for c in centres]
    if var.absent:
        labels.append("absent")
    return labels


def _axis_label(discretizer: Discretizer, j: int) -> str:
    var = discretizer.variables[j]
    return f"{var.name} [{var.unit}]" if var.unit else var.name


def _set_ticks(ax: Any, axis: str, labels: list[str]) -> None:
    step = max(1, -(-len(labels) // 6))
    pos = list(range(0, len(labels), step))
    if labels and labels[-1] == "absent" and pos[-1] != len(labels) - 1:
        pos.append(len(labels) - 1)
    getattr(ax, f"set_{axis}ticks")(pos)
    rotation = 45 if axis == "x" else 0
    getattr(ax, f"set_{axis}ticklabels")([labels[p] for p in pos], fontsize=7, rotation=rotation)


def coverage_figure(
    counts: ArrayLike, discretizer: Discretizer, *, title: str | None = None
) -> Figure:
    """Histograms per variable (top) and 2-D projections per pair (bottom)."""
    arr = _check(np.asarray(counts), discretizer)
    n = discretizer.n_vars
    pairs = list(itertools.combinations(range(n), 2))
    cols = max(n, len(pairs), 1)
    rows = 2 if pairs else 1
    fig = Figure(figsize=(3.4 * cols, 3.0 * rows), layout="constrained")
    summary = coverage_summary(arr, discretizer)
    head = title or "State-space coverage"
    fig.suptitle(
        f"{head}: {summary['cells_visited']} / {summary['n_states']} cells "
        f"({100 * summary['fraction_visited']:.1f}%), {summary['n_frames']} frames",
        fontsize=10,
    )
    for j in range(n):
        ax = fig.add_subplot(rows, cols, j + 1)
        hist = _marginal(arr, (j,))
        colours = ["tab:blue"] * len(hist)
        if discretizer.absent_bin[j] is not None:
            colours[-1] = "tab:grey"
        ax.bar(np.arange(len(hist)), hist, color=colours)
        _set_ticks(ax, "x", _tick_labels(discretizer, j))
        ax.set_xlabel(_axis_label(discretizer, j), fontsize=8)
        ax.set_ylabel("frames", fontsize=8)
    for k, (a, b) in enumerate(pairs):
        ax = fig.add_subplot(rows, cols, cols + k + 1)
        proj = _marginal(arr, (a, b)).astype(np.float64)
        masked = np.ma.masked_equal(proj.T, 0.0)
        vmax = max(float(proj.max()), 1.0)
        image = ax.imshow(
            masked, origin="lower", aspect="auto", cmap="viridis", norm=LogNorm(1.0, vmax)
        )
        ax.set_facecolor("white")
        _set_ticks(ax, "x", _tick_labels(discretizer, a))
        _set_ticks(ax, "y", _tick_labels(discretizer, b))
        ax.set_xlabel(_axis_label(discretizer, a), fontsize=8)
        ax.set_ylabel(_axis_label(discretizer, b), fontsize=8)
        frac = summary["pairs"][f"{discretizer.names[a]}/{discretizer.names[b]}"]
        ax.set_title(f"{100 * frac:.1f}% of projection visited", fontsize=8)
        fig.colorbar(image, ax=ax, shrink=0.8, label="frames")
    return fig


def save_coverage_png(
    counts: ArrayLike, discretizer: Discretizer, path: str | Path, *, title: str | None = None
) -> Path:
    """Write :func:`coverage_figure` as a PNG; returns the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    coverage_figure(counts, discretizer, title=title).savefig(out, dpi=100)
    return out

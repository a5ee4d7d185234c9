"""Receptive fields of one action unit, like the paper's Fig. 7.

The weights ``W[action, states]`` of one action unit are shown over two
state variables, one panel per fixed value of a third (further variables
are fixed at their middle regular bin). Diverging colormap ``RdBu`` with
symmetric limits: excitatory weights blue, inhibitory red; unlearned cells
(weight exactly 0) are white.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from dockrl.errors import EvaluationError


def default_fixed_bins(size: int, absent: int | None, n: int = 4) -> list[int]:
    """Up to ``n`` evenly spread regular bins of a variable (its absent bin excluded).

    >>> default_fixed_bins(10, None)
    [0, 3, 6, 9]
    >>> default_fixed_bins(3, 2)
    [0, 1]
    """
    regular = [b for b in range(size) if b != absent]
    if len(regular) <= n:
        return regular
    picks = np.unique(np.round(np.linspace(0, len(regular) - 1, n)).astype(int))
    return [regular[int(p)] for p in picks]


def receptive_field_slices(
    weights: NDArray[np.float64],
    shape: Sequence[int],
    action: int,
    *,
    axes: tuple[int, int] = (0, 1),
    fixed_axis: int | None = None,
    fixed_bins: Sequence[int] | None = None,
    absent_bin: Sequence[int | None] | None = None,
) -> tuple[list[int], list[NDArray[np.float64]]]:
    """The 2-D weight slices ``[axes[0], axes[1]]`` of one action, per fixed bin.

    >>> w = np.arange(8.0).reshape(1, 8)
    >>> bins, panels = receptive_field_slices(w, (2, 2, 2), 0, fixed_axis=2, fixed_bins=[1])
    >>> bins, panels[0].tolist()
    ([1], [[1.0, 3.0], [5.0, 7.0]])
    """
    shape = tuple(int(s) for s in shape)
    if weights.ndim != 2 or weights.shape[1] != int(np.prod(shape)):
        msg = f"receptive field: weights: shape {weights.shape} does not fit states {shape}"
        raise EvaluationError(msg)
    if not 0 <= action < weights.shape[0]:
        msg = f"receptive field: action: {action} not in 0..{weights.shape[0] - 1}"
        raise EvaluationError(msg)
    n = len(shape)
    if n < 2 or len(set(axes)) != 2 or not all(0 <= a < n for a in axes):
        msg = f"receptive field: axes: need two distinct variables of {n}, got {axes}"
        raise EvaluationError(msg)
    absent = list(absent_bin) if absent_bin is not None else [None] * n
    grid = weights[action].reshape(shape)
    others = [d for d in range(n) if d not in axes]
    if fixed_axis is None and others:
        fixed_axis = others[0]
    if fixed_axis is not None and (fixed_axis in axes or not 0 <= fixed_axis < n):
        msg = f"receptive field: fixed_axis: {fixed_axis} must be a third variable"
        raise EvaluationError(msg)
    if fixed_axis is None:
        panel = grid if axes[0] < axes[1] else grid.T
        return [0], [np.asarray(panel)]
    bins = (
        list(fixed_bins)
        if fixed_bins is not None
        else default_fixed_bins(shape[fixed_axis], absent[fixed_axis])
    )
    panels = []
    for b in bins:
        if not 0 <= b < shape[fixed_axis]:
            msg = f"receptive field: fixed_bins: {b} not in 0..{shape[fixed_axis] - 1}"
            raise EvaluationError(msg)
        index: list[int | slice] = []
        for d in range(n):
            if d in axes:
                index.append(slice(None))
            elif d == fixed_axis:
                index.append(b)
            else:
                index.append(default_fixed_bins(shape[d], absent[d], 1)[0])
        panel = grid[tuple(index)]
        panels.append(np.asarray(panel if axes[0] < axes[1] else panel.T))
    return bins, panels


def plot_receptive_fields(
    weights: NDArray[np.float64],
    shape: Sequence[int],
    action: int,
    *,
    names: Sequence[str] | None = None,
    action_name: str | None = None,
    axes: tuple[int, int] = (0, 1),
    fixed_axis: int | None = None,
    fixed_bins: Sequence[int] | None = None,
    fixed_labels: Sequence[str] | None = None,
    absent_bin: Sequence[int | None] | None = None,
    title: str | None = None,
    out: str | Path | None = None,
) -> Figure:
    """Plot (and with ``out`` save as PNG) the receptive fields of one action unit.

    ``axes[0]`` runs horizontally, ``axes[1]`` vertically (origin lower left).
    """
    bins, panels = receptive_field_slices(
        weights, shape, action, axes=axes, fixed_axis=fixed_axis, fixed_bins=fixed_bins,
        absent_bin=absent_bin,
    )  # fmt: skip
    names = list(names) if names is not None else [f"s{d}" for d in range(len(shape))]
    others = [d for d in range(len(shape)) if d not in axes]
    fixed = fixed_axis if fixed_axis is not None else (others[0] if others else None)
    vmax = max(float(np.abs(p).max()) for p in panels) or 1.0
    cmap = matplotlib.colormaps["RdBu"].with_extremes(bad="white")
    fig = Figure(figsize=(3.2 * len(panels) + 0.8, 3.4), layout="constrained")
    axs = fig.subplots(
        1, len(panels), squeeze=False,
    )  # fmt: skip
    image = None
    for k, (ax, panel) in enumerate(zip(axs[0], panels, strict=True)):
        masked = np.ma.masked_where(panel.T == 0.0, panel.T)
        image = ax.imshow(masked, cmap=cmap, vmin=-vmax, vmax=vmax, origin="lower", aspect="auto")
        ax.set_xlabel(names[axes[0]])
        ax.set_ylabel(names[axes[1]])
        if fixed is not None:
            label = fixed_labels[k] if fixed_labels is not None else f"bin {bins[k]}"
            ax.set_title(f"{names[fixed]} = {label}", fontsize=9)
    if image is not None:
        fig.colorbar(image, ax=list(axs[0]), shrink=0.85, label="weight")
    unit = action_name if action_name is not None else f"action {action}"
    fig.suptitle(title or f"Receptive field of action unit {unit}", fontsize=10)
    if out is not None:
        try:
            fig.savefig(out, dpi=100, bbox_inches="tight")
        except OSError as err:
            msg = f"{out}: cannot write figure: {err}"
            raise EvaluationError(msg) from err
    return fig

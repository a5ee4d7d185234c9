"""The plot of a sweep: metrics against one swept parameter, one line per series.

``series`` maps a label (the other swept parameters' values) to
``(x, point)`` pairs, where ``point[metric]`` is the mean over seeds and
``point[metric + ".ci95"]`` its interval. Numeric x values are drawn on a
numeric axis, others as categories in the order given. A metric whose means
all lie in [0, 1] is a rate: its bars are clipped to [0, 1], as the sweep's
tables clip them; one whose means are all >= 0 (steps, counts) has its bars
clipped at 0 (a t interval over few seeds can reach below either).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from dockrl.errors import ReportError


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def sweep_plot(
    param: str,
    metrics: Sequence[str],
    series: Mapping[str, Sequence[tuple[Any, Mapping[str, Any]]]],
    *,
    title: str,
) -> Any:
    """One panel per metric (mean with 95% bars) against ``param``."""
    if not metrics or not series:
        msg = f"sweep plot: {param}: need at least one metric and one series"
        raise ReportError(msg)
    xs = [x for pts in series.values() for x, _ in pts]
    numeric = all(_is_number(x) for x in xs)
    cats = list(dict.fromkeys(str(x) for x in xs))
    fig = Figure(figsize=(4.2 * len(metrics), 3.6))
    axes = fig.subplots(1, len(metrics), squeeze=False)
    for ax, metric in zip(axes[0], metrics, strict=True):
        means = [p[1].get(metric) for pts in series.values() for p in pts]
        rate = all(m is None or 0.0 <= m <= 1.0 for m in means)
        floor = 0.0 if all(m is None or m >= 0.0 for m in means) else -np.inf
        ceiling = 1.0 if rate else np.inf
        for label, pts in series.items():
            pts = sorted(pts, key=lambda p: p[0]) if numeric else list(pts)
            x = np.array(
                [float(p[0]) if numeric else cats.index(str(p[0])) for p in pts], dtype=float
            )
            y = np.array([np.nan if p[1].get(metric) is None else p[1][metric] for p in pts])
            ci = [p[1].get(f"{metric}.ci95") or [np.nan, np.nan] for p in pts]
            lo = np.array([np.nan if c[0] is None else c[0] for c in ci], dtype=float)
            hi = np.array([np.nan if c[1] is None else c[1] for c in ci], dtype=float)
            lo, hi = np.clip(lo, floor, ceiling), np.clip(hi, floor, ceiling)
            err = np.nan_to_num(np.maximum(np.vstack([y - lo, hi - y]), 0.0))
            ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=label)
        if not numeric:
            ax.set_xticks(range(len(cats)), cats)
        if rate:
            ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel(param)
        ax.set_ylabel(metric)
        ax.grid(True, color="0.9")
    axes[0][0].legend(loc="best", fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig

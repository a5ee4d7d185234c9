"""Plots: receptive fields (Fig. 7), trajectories (Fig. 8), coverage maps, refinement.

Every plot is drawn on a plain :class:`matplotlib.figure.Figure`, never through
``pyplot`` and never by switching the backend, so importing or calling dockrl
in a notebook or a GUI program leaves its matplotlib set-up as it was.
"""

from __future__ import annotations

import textwrap
from typing import Any


def fit_title(fig: Any, title: str, *, fontsize: float, axes_fraction: float = 1.0) -> str:
    """``title`` wrapped so that no line is wider than the figure (no cropped title).

    ``axes_fraction`` is the share of the figure width the title may use.
    A character of a sans-serif font is at most ~0.62 of its size wide.

    >>> from matplotlib.figure import Figure
    >>> fit_title(Figure(figsize=(2, 1)), "a b " * 20, fontsize=10).count("\\n") > 0
    True
    """
    width_pt = fig.get_figwidth() * 72 * axes_fraction
    chars = max(10, int(width_pt / (0.62 * fontsize)))
    lines = []
    for line in title.split("\n"):
        lines += textwrap.wrap(line, chars, break_long_words=True) or [""]
    return "\n".join(lines)

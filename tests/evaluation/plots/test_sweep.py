"""The sweep plot: bars of rates stay in [0, 1], of non-negative metrics above 0."""

from __future__ import annotations

import numpy as np
import pytest

from dockrl.errors import ReportError
from dockrl.evaluation.plots.sweep import sweep_plot


def _bar_ends(fig, panel: int) -> tuple[float, float]:
    """Lowest and highest end of the error bars drawn in ``panel``."""
    ax = fig.axes[panel]
    ends = [seg[:, 1] for coll in ax.collections for seg in coll.get_segments()]
    values = np.concatenate(ends)
    return float(values.min()), float(values.max())


def test_bars_are_clipped_to_what_the_metric_can_be() -> None:
    # a t interval over few seeds: success 0.1 [-0.15, 0.34], 0.9 [0.6, 1.2];
    # steps 80 [-800, 960]; a signed difference -0.2 [-0.5, 0.1] is left alone
    points = [
        (0.0, {"success": 0.1, "success.ci95": [-0.15, 0.34], "steps": 80.0,
               "steps.ci95": [-800.0, 960.0], "diff": -0.2, "diff.ci95": [-0.5, 0.1]}),
        (1.0, {"success": 0.9, "success.ci95": [0.6, 1.2], "steps": 20.0,
               "steps.ci95": [10.0, 30.0], "diff": 0.3, "diff.ci95": [0.1, 0.5]}),
    ]  # fmt: skip
    fig = sweep_plot("sigma", ["success", "steps", "diff"], {"all": points}, title="t")
    assert _bar_ends(fig, 0) == pytest.approx((0.0, 1.0))
    assert _bar_ends(fig, 1) == pytest.approx((0.0, 960.0))
    assert _bar_ends(fig, 2) == pytest.approx((-0.5, 0.5))


def test_a_plot_needs_a_metric_and_a_series() -> None:
    with pytest.raises(ReportError, match="sweep plot: sigma: need at least one metric"):
        sweep_plot("sigma", [], {"all": []}, title="t")

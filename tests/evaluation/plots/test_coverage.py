"""Tests of dockrl.evaluation.plots.coverage: counts, summary figures, the PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.spec.discretizer import Discretizer, load_preset
from dockrl.errors import EvaluationError
from dockrl.evaluation.plots.coverage import (
    coverage_counts,
    coverage_figure,
    coverage_summary,
    save_coverage_png,
)


def test_counts_and_summary_on_backward_preset() -> None:
    disc = load_preset("dock-backward").discretizer
    bins = np.array([[10, 0, 0], [10, 0, 0], [3, 4, 14], [0, 10, 7]])
    counts = coverage_counts(disc.ravel(bins), disc)
    assert counts.shape == (11, 11, 15)
    assert counts[10, 0, 0] == 2 and counts[3, 4, 14] == 1
    summary = coverage_summary(counts, disc)
    assert summary["cells_visited"] == 3
    assert summary["n_frames"] == 4
    assert summary["fraction_visited"] == pytest.approx(3 / 1815, abs=1e-6)
    assert summary["per_variable"]["size_left"][10] == 2  # absent value, last bin
    assert sum(summary["per_variable"]["head_pan"]) == 4
    # size_left/size_right projection: cells (10,0), (3,4), (0,10) of 121
    assert summary["pairs"]["size_left/size_right"] == pytest.approx(3 / 121, abs=1e-6)
    assert summary["absent_bin"] == [10, 10, None]


def test_counts_reject_out_of_range_index_and_wrong_shape() -> None:
    disc = Discretizer.integer_grid({"x": (0, 2), "y": (0, 2)})
    with pytest.raises(EvaluationError, match=r"state_index: values outside \[0, 9\)"):
        coverage_counts([9], disc)
    with pytest.raises(EvaluationError, match=r"counts: shape \(3,\) does not match"):
        coverage_summary(np.zeros(3), disc)


def test_figure_has_histograms_and_pair_maps() -> None:
    disc = load_preset("dock-forward").discretizer
    rng = np.random.default_rng(0)
    counts = coverage_counts(rng.integers(0, disc.n_states, 50), disc)
    fig = coverage_figure(counts, disc, title="forward")
    assert len(fig.axes) == 3 + 3 + 3  # 3 histograms, 3 pair maps, 3 colour bars
    assert "forward" in fig.get_suptitle()
    hist_heights = [p.get_height() for p in fig.axes[0].patches]
    assert sum(hist_heights) == 50


def test_gridworld_figure_single_pair(tmp_path: Path) -> None:
    disc = load_preset("gridworld-25").discretizer
    counts = coverage_counts(np.arange(0, 625, 7), disc)
    fig = coverage_figure(counts, disc)
    assert len(fig.axes) == 2 + 1 + 1
    assert "90 / 625 cells (14.4%)" in fig.get_suptitle()
    path = save_coverage_png(counts, disc, tmp_path / "sub" / "coverage.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

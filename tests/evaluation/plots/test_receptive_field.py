"""Receptive-field plot: slices of one action unit, colours, errors."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from dockrl.errors import EvaluationError
from dockrl.evaluation.plots.receptive_field import (
    plot_receptive_fields,
    receptive_field_slices,
)


def test_slices_pick_one_action_and_fixed_values() -> None:
    shape = (3, 4, 5)
    w = np.zeros((2, 60))
    w[1] = np.arange(60.0)
    bins, panels = receptive_field_slices(w, shape, 1, fixed_axis=2, fixed_bins=[0, 4])
    assert bins == [0, 4]
    grid = np.arange(60.0).reshape(shape)
    np.testing.assert_array_equal(panels[0], grid[:, :, 0])
    np.testing.assert_array_equal(panels[1], grid[:, :, 4])
    _, swapped = receptive_field_slices(w, shape, 1, axes=(1, 0), fixed_bins=[2])
    np.testing.assert_array_equal(swapped[0], grid[:, :, 2].T)
    # default fixed values skip the absent bin (last bin of variable 2)
    bins, _ = receptive_field_slices(w, shape, 1, absent_bin=(None, None, 4))
    assert 4 not in bins and len(bins) == 4


def test_png_colours(tmp_path: Path) -> None:
    w = np.zeros((1, 25))
    w[0, 12] = 1.0  # excitatory at (2, 2)
    w[0, 0] = -1.0  # inhibitory at (0, 0)
    out = tmp_path / "fields.png"
    plot_receptive_fields(w, (5, 5), 0, names=["x", "y"], action_name="F", out=out)
    img = mpimg.imread(out)[..., :3]
    colours = img.reshape(-1, 3)
    bluish = (colours[:, 2] > 0.4) & (colours[:, 0] < 0.2)
    reddish = (colours[:, 0] > 0.4) & (colours[:, 2] < 0.2)
    white = np.all(colours > 0.99, axis=1)
    assert bluish.sum() > 100 and reddish.sum() > 100 and white.sum() > 1000


def test_errors() -> None:
    w = np.zeros((2, 12))
    with pytest.raises(EvaluationError, match="weights: shape"):
        receptive_field_slices(w, (5, 5), 0)
    with pytest.raises(EvaluationError, match=r"action: 2 not in 0..1"):
        receptive_field_slices(w, (3, 4), 2)
    with pytest.raises(EvaluationError, match="axes: need two distinct"):
        receptive_field_slices(w, (3, 4), 0, axes=(0, 0))
    with pytest.raises(EvaluationError, match="fixed_bins: 9"):
        receptive_field_slices(np.zeros((1, 24)), (2, 3, 4), 0, fixed_bins=[9])

"""State activations: Eq. 8 normalization, truncation, absent values, Eq. 2."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from dockrl.errors import TrainingError
from dockrl.training.activation import (
    GaussianActivation,
    SingleActivation,
    activation_from_dict,
    dense,
)


def brute_force_eq8(shape: tuple[int, ...], centre: tuple[int, ...], sigma: float) -> np.ndarray:
    """Eq. 8 over every state, N chosen so the activations sum to 1."""
    out = np.zeros(shape)
    for cell in itertools.product(*(range(n) for n in shape)):
        d2 = sum((c - m) ** 2 for c, m in zip(cell, centre, strict=True))
        out[cell] = np.exp(-d2 / (2 * sigma**2))
    return (out / out.sum()).reshape(-1)


@pytest.mark.parametrize("centre", [(0, 0), (3, 4), (6, 2)])
def test_full_gaussian_matches_eq8(centre: tuple[int, int]) -> None:
    g = GaussianActivation((7, 5), sigma=0.85, radius=None)
    s = dense(g, centre)
    assert s.sum() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(s, brute_force_eq8((7, 5), centre, 0.85), atol=1e-12)


def test_truncated_kernel_agrees_within_truncation_error() -> None:
    shape = (25, 25)
    full = GaussianActivation(shape, 0.85, radius=None)
    for radius in (2.0, 3.0, 4.0):
        trunc = GaussianActivation(shape, 0.85, radius=radius)
        # mass of a 2-D Gaussian beyond r sigma is exp(-r^2 / 2) (continuous bound)
        bound = 2 * np.exp(-(radius**2) / 2) + 1e-12
        for centre in [(12, 12), (0, 0), (0, 12)]:
            a, b = dense(full, centre), dense(trunc, centre)
            assert b.sum() == pytest.approx(1.0, abs=1e-12)
            assert np.abs(a - b).sum() <= bound
        assert len(trunc.offsets) < len(full.offsets)


def test_kernel_is_clipped_and_renormalized_at_borders() -> None:
    g = GaussianActivation((5, 5), 0.85)
    idx, w = g.sparse([0, 0])
    assert w.sum() == pytest.approx(1.0)
    assert idx.min() >= 0 and idx.max() < 25
    assert len(idx) < len(g.offsets)
    centre = int(np.argmax(w))
    assert idx[centre] == 0


def test_per_dimension_sigma_and_zero_sigma() -> None:
    g = GaussianActivation((5, 5, 3), sigma=(1.0, 0.5, 0.0))
    s = dense(g, (2, 2, 1)).reshape(5, 5, 3)
    assert s.sum() == pytest.approx(1.0)
    assert np.all(s[:, :, [0, 2]] == 0.0)  # sigma 0: a delta along the third variable
    assert s[3, 2, 1] > s[2, 3, 1]  # wider along the first variable


def test_absent_value_is_not_blurred() -> None:
    # variable 0 has 4 regular bins and the absent bin 4
    g = GaussianActivation((5, 3), 0.85, absent_bin=(4, None))
    absent = dense(g, (4, 1)).reshape(5, 3)
    assert absent[4].sum() == pytest.approx(1.0)  # a delta at the absent bin along var 0
    assert absent[4, 0] > 0 and absent[4, 2] > 0  # still Gaussian along var 1
    present = dense(g, (3, 1)).reshape(5, 3)
    assert present[4].sum() == 0.0  # a present value never activates the absent bin
    assert present.sum() == pytest.approx(1.0)


def test_single_activation_reduces_eq1_to_eq2() -> None:
    single = SingleActivation((4, 3))
    idx, w = single.sparse([2, 1])
    assert idx.tolist() == [7] and w.tolist() == [1.0]
    W = np.random.default_rng(0).normal(size=(5, 12))
    h = W[:, idx] @ w  # Eq. 1 with the one-hot s
    np.testing.assert_array_equal(h, W[:, 7])  # Eq. 2


def test_sparse_batch_matches_sparse() -> None:
    g = GaussianActivation((6, 6), 0.85)
    bins = np.array([[0, 0], [2, 3], [5, 5]])
    idx, w = g.sparse_batch(bins)
    for k, b in enumerate(bins):
        ref = dense(g, b)
        got = np.zeros(36)
        np.add.at(got, idx[k], w[k])
        np.testing.assert_allclose(got, ref, atol=1e-15)


def test_sparse_batch_with_absent_values_matches_sparse() -> None:
    # the dock-backward layout: two variables with an absent value (their last bin)
    # and one without; a batch mixing present and absent centres, one per row
    g = GaussianActivation((6, 6, 5), 0.85, absent_bin=(5, 5, None))
    bins = np.array([[0, 0, 0], [5, 2, 1], [3, 5, 4], [5, 5, 2], [4, 4, 3], [5, 0, 0]])
    idx, w = g.sparse_batch(bins)
    assert idx.shape == w.shape == (len(bins), len(g.offsets))
    for k, b in enumerate(bins):
        ref = dense(g, b)
        got = np.zeros(g.n_states)
        np.add.at(got, idx[k], w[k])
        np.testing.assert_allclose(got, ref, atol=1e-15)
        grid = got.reshape(g.shape)
        for d in (0, 1):
            if b[d] == 5:  # absent centre: a delta at the absent bin along d
                assert np.take(grid, 5, axis=d).sum() == pytest.approx(1.0)
            else:  # present centre: the absent bin is never activated
                assert np.take(grid, 5, axis=d).sum() == 0.0


def test_large_state_space_is_cheap() -> None:
    g = GaussianActivation((100, 100, 100), 0.85)
    idx, w = g.sparse([50, 50, 50])
    assert g.n_states == 10**6
    assert len(idx) == len(g.offsets) < 200
    assert w.sum() == pytest.approx(1.0)


def test_round_trip_dict() -> None:
    g = GaussianActivation((5, 4), (0.85, 1.2), 2.5, (None, 3))
    back = activation_from_dict(g.to_dict())
    np.testing.assert_array_equal(dense(back, (1, 1)), dense(g, (1, 1)))


def test_errors() -> None:
    with pytest.raises(TrainingError, match="sigma: need 2 finite values"):
        GaussianActivation((5, 5), sigma=-1.0)
    with pytest.raises(
        TrainingError, match=r"sigma: need 2 finite values >= 0, got \(0\.5, 0\.5, 0\.5\)"
    ):
        GaussianActivation((5, 5), sigma=(0.5, 0.5, 0.5))
    with pytest.raises(TrainingError, match="sigma: need 2 finite values"):
        GaussianActivation((5, 5), sigma=[[0.5, 0.5]])
    assert GaussianActivation((5, 5), sigma=[0.5]).sigma.tolist() == [0.5, 0.5]
    with pytest.raises(TrainingError, match="radius"):
        GaussianActivation((5, 5), radius=0.0)
    with pytest.raises(TrainingError, match=r"absent_bin\[0\]: 7 outside"):
        GaussianActivation((5, 5), absent_bin=(7, None))
    with pytest.raises(TrainingError, match="bins: values outside the grid"):
        GaussianActivation((5, 5)).sparse([5, 0])
    with pytest.raises(TrainingError, match="bins: expected integer"):
        SingleActivation((5, 5)).sparse([1.5, 0.0])
    with pytest.raises(TrainingError, match="bins: expected last dimension 2"):
        SingleActivation((5, 5)).sparse([1, 0, 0])
    with pytest.raises(TrainingError, match="kind: expected one of"):
        activation_from_dict({"kind": "tile"})
    with pytest.raises(TrainingError, match="shape"):
        SingleActivation(())

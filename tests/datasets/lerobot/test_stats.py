"""Stats: per-episode values and exact aggregation, checked against numpy."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dockrl.datasets.lerobot.stats import (
    QUANTILES,
    ImageHistogram,
    aggregate_numeric,
    histogram_quantiles,
    load_stats,
    numeric_stats,
    pool_moments,
    write_stats,
)
from dockrl.errors import DatasetError

QS = list(QUANTILES.values())


def test_numeric_stats_match_numpy_and_keep_dtypes() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 3)).astype(np.float32)
    s = numeric_stats(x)
    np.testing.assert_allclose(s["mean"], x.astype(np.float64).mean(axis=0))
    np.testing.assert_allclose(s["std"], x.astype(np.float64).std(axis=0))
    np.testing.assert_allclose(s["q90"], np.quantile(x.astype(np.float64), 0.9, axis=0))
    assert s["min"].dtype == np.float64 and s["count"].tolist() == [50]
    ints = numeric_stats(np.array([[3], [1], [2]], np.int64))
    assert ints["min"].dtype == np.int64 and ints["max"].tolist() == [3]
    bools = numeric_stats(np.array([[False], [True], [False], [False]]))
    assert bools["max"].dtype == np.bool_ and bools["mean"].tolist() == [0.25]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(0, 255), min_size=1, max_size=300))
def test_histogram_quantiles_equal_numpy(values: list[int]) -> None:
    data = np.array(values)
    hist = np.bincount(data, minlength=256)[None, :]
    np.testing.assert_allclose(histogram_quantiles(hist, QS)[:, 0], np.quantile(data, QS))


def test_image_histogram_stats_equal_numpy_on_all_pixels() -> None:
    rng = np.random.default_rng(1)
    frames = rng.integers(0, 256, size=(7, 6, 5, 3), dtype=np.uint8)
    hist = ImageHistogram()
    for f in frames:
        hist.add(f)
    s = hist.stats()
    px = frames.reshape(-1, 3).astype(np.float64) / 255.0
    assert s["mean"].shape == (3, 1, 1) and s["count"].tolist() == [7]
    np.testing.assert_allclose(s["mean"][:, 0, 0], px.mean(axis=0))
    np.testing.assert_allclose(s["std"][:, 0, 0], px.std(axis=0))
    np.testing.assert_allclose(s["min"][:, 0, 0], px.min(axis=0))
    np.testing.assert_allclose(s["max"][:, 0, 0], px.max(axis=0))
    for name, q in QUANTILES.items():
        np.testing.assert_allclose(s[name][:, 0, 0], np.quantile(px, q, axis=0), atol=1e-12)


def test_merged_histograms_equal_stats_of_the_concatenation() -> None:
    rng = np.random.default_rng(2)
    a = rng.integers(0, 100, size=(3, 4, 4, 3), dtype=np.uint8)
    b = rng.integers(150, 256, size=(5, 4, 4, 3), dtype=np.uint8)
    ha, hb, hall = ImageHistogram(), ImageHistogram(), ImageHistogram()
    for f in a:
        ha.add(f)
        hall.add(f)
    for f in b:
        hb.add(f)
        hall.add(f)
    ha.merge(hb)
    for name, value in hall.stats().items():
        np.testing.assert_allclose(ha.stats()[name], value)


def test_aggregation_equals_numpy_on_concatenated_episodes() -> None:
    rng = np.random.default_rng(3)
    episodes = [rng.normal(loc=i, scale=1 + i, size=(n, 2)) for i, n in enumerate((5, 40, 13))]
    full = np.concatenate(episodes)
    agg = aggregate_numeric([numeric_stats(e) for e in episodes], full)
    np.testing.assert_allclose(agg["mean"], full.mean(axis=0))
    np.testing.assert_allclose(agg["std"], full.std(axis=0))
    np.testing.assert_array_equal(agg["min"], full.min(axis=0))
    np.testing.assert_array_equal(agg["max"], full.max(axis=0))
    assert agg["count"].tolist() == [58]
    for name, q in QUANTILES.items():
        np.testing.assert_allclose(agg[name], np.quantile(full, q, axis=0))


def test_quantiles_are_not_a_weighted_mean_of_episode_quantiles() -> None:
    """The lerobot #4156 mistake: averaging per-episode q01 is not the pooled q01."""
    episodes = [np.arange(0, 10, dtype=float)[:, None], np.arange(10, 30, dtype=float)[:, None]]
    per = [numeric_stats(e) for e in episodes]
    weighted = sum(len(e) * s["q01"] for e, s in zip(episodes, per, strict=True)) / 30
    agg = aggregate_numeric(per, np.concatenate(episodes))
    assert agg["q01"][0] == pytest.approx(0.29)
    assert weighted[0] == pytest.approx((10 * 0.09 + 20 * 10.19) / 30)  # 6.82, far off


def test_pool_moments_single_frame_episodes() -> None:
    episodes = [np.array([[v]]) for v in (1.0, 5.0, 9.0)]
    pooled = pool_moments([numeric_stats(e) for e in episodes])
    assert pooled["mean"].tolist() == [5.0]
    assert pooled["std"][0] == pytest.approx(np.std([1.0, 5.0, 9.0]))


def test_stats_json_round_trip(tmp_path: Path) -> None:
    s = {"a": numeric_stats(np.array([[1, 2], [3, 4]], np.int64))}
    write_stats(s, tmp_path / "stats.json")
    raw = json.loads((tmp_path / "stats.json").read_text())
    assert raw["a"]["min"] == [1, 2] and raw["a"]["count"] == [2]
    back = load_stats(tmp_path / "stats.json")
    np.testing.assert_array_equal(back["a"]["q50"], s["a"]["q50"])
    assert load_stats(tmp_path / "absent.json") == {}


def test_load_stats_errors(tmp_path: Path) -> None:
    (tmp_path / "bad.json").write_text("[1")
    with pytest.raises(DatasetError, match=r"bad\.json: line 1: not valid JSON"):
        load_stats(tmp_path / "bad.json")
    (tmp_path / "list.json").write_text("[1]")
    with pytest.raises(DatasetError, match=r"list\.json: top level: expected a JSON object"):
        load_stats(tmp_path / "list.json")
    (tmp_path / "feat.json").write_text('{"x": 3}')
    with pytest.raises(DatasetError, match=r"feat\.json: x: expected an object of stats"):
        load_stats(tmp_path / "feat.json")


def test_empty_inputs_raise() -> None:
    with pytest.raises(ValueError, match="non-empty"):
        numeric_stats(np.zeros((0, 2)))
    with pytest.raises(ValueError, match="no frames"):
        ImageHistogram().stats()
    with pytest.raises(ValueError, match="no episodes"):
        pool_moments([])


def test_image_histogram_counts_equal_numpy_bincount_for_strided_input():
    import numpy as np

    from dockrl.datasets.lerobot.stats import ImageHistogram

    rng = np.random.default_rng(7)
    img = rng.integers(0, 256, (40, 64, 3), dtype=np.uint8)[:, ::2]  # non-contiguous view
    h = ImageHistogram()
    h.add(img)
    want = np.stack([np.bincount(img[..., c].ravel(), minlength=256) for c in range(3)])
    assert (h.counts == want).all()
    assert h.frames == 1

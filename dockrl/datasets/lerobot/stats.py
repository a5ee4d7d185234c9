"""Per-episode and dataset statistics (min, max, mean, std, count, q01 ... q99).

What dockrl computes, and how it differs from lerobot 0.4.4:

- **Per episode** (``stats/<feature>/<stat>`` columns of ``meta/episodes``):
  numeric features use every frame: ``min``/``max`` in the feature's dtype,
  ``mean``/``std`` (population, ``ddof=0``) and the quantiles exactly as
  ``numpy.quantile(..., method="linear")`` over the episode's frames.
  Image/video features use *every pixel of every frame*, per channel, scaled
  to [0, 1], shaped (3, 1, 1) as lerobot; they are computed from an exact
  256-bin histogram per channel (pixels are uint8, so nothing is lost).
- **Dataset** (``meta/stats.json``): ``min``/``max`` are the min/max of the
  episodes'; ``count`` the sum; ``mean`` and ``std`` by the exact pooled
  formula ``M = Σ nᵢmᵢ / N``, ``V = Σ nᵢ(sᵢ² + (mᵢ − M)²) / N``. Quantiles are
  *not* merged from the per-episode quantiles: for numeric features the writer
  re-reads the low-dimensional columns of the data parquet at finalize and
  takes exact quantiles over all frames; for images the per-channel
  histograms are summed and the quantiles read off the merged histogram,
  which is exact as well. lerobot's aggregation instead averaged per-episode
  quantiles weighted by episode length (lerobot issue #4156), which is not
  a quantile of the pooled data (e.g. its ``q01`` of ``index`` in the
  0.4.4 fixture is 9.87 where the true value is 0.29).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from dockrl.datasets.lerobot.info import Feature
from dockrl.errors import DatasetError
from dockrl.io.jsonio import read_json_object, write_json

NDArray = npt.NDArray[Any]

QUANTILES: dict[str, float] = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}
STAT_NAMES: tuple[str, ...] = ("min", "max", "mean", "std", "count", *QUANTILES)

Stats = dict[str, NDArray]


def _minmax_dtype(dtype: np.dtype[Any]) -> np.dtype[Any]:
    """min/max keep bool and integer dtypes; floats become float64.

    >>> _minmax_dtype(np.dtype("float32")), _minmax_dtype(np.dtype("int32"))
    (dtype('float64'), dtype('int64'))
    """
    if dtype == np.bool_:
        return np.dtype(np.bool_)
    if np.issubdtype(dtype, np.integer):
        return np.dtype(np.int64)
    return np.dtype(np.float64)


def numeric_stats(values: npt.ArrayLike) -> Stats:
    """Stats of a (T, n) array over its frames (axis 0).

    >>> s = numeric_stats(np.array([[1.0], [2.0], [3.0], [4.0]]))
    >>> float(s["mean"][0]), float(s["q50"][0]), int(s["count"][0])
    (2.5, 2.5, 4)
    """
    arr = np.asarray(values)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] == 0:
        msg = f"numeric_stats: need a non-empty (T, n) array, got shape {arr.shape}"
        raise ValueError(msg)
    as_float = arr.astype(np.float64)
    out: Stats = {
        "min": arr.min(axis=0).astype(_minmax_dtype(arr.dtype)),
        "max": arr.max(axis=0).astype(_minmax_dtype(arr.dtype)),
        "mean": as_float.mean(axis=0),
        "std": as_float.std(axis=0),
        "count": np.array([arr.shape[0]], dtype=np.int64),
    }
    qs = np.quantile(as_float, list(QUANTILES.values()), axis=0)
    for i, name in enumerate(QUANTILES):
        out[name] = qs[i]
    return out


def histogram_quantiles(counts: npt.ArrayLike, qs: Iterable[float]) -> NDArray:
    """Exact ``numpy.quantile`` (linear) of integer data given as histograms.

    ``counts`` is (C, B): for each of C channels how often each value 0..B-1
    occurs. Returns (len(qs), C) float64.

    >>> data = np.array([0, 0, 3, 5, 5, 5, 9])
    >>> h = np.bincount(data, minlength=10)[None, :]
    >>> bool(np.allclose(histogram_quantiles(h, [0.1, 0.5, 0.9])[:, 0],
    ...                  np.quantile(data, [0.1, 0.5, 0.9])))
    True
    """
    hist = np.asarray(counts, dtype=np.int64)
    cum = np.cumsum(hist, axis=1)
    n = int(cum[0, -1])
    if n == 0:
        msg = "histogram_quantiles: empty histogram"
        raise ValueError(msg)
    q_arr = np.asarray(list(qs), dtype=np.float64)
    h = (n - 1) * q_arr
    lo = np.floor(h).astype(np.int64)
    hi = np.minimum(lo + 1, n - 1)
    frac = h - lo
    out = np.empty((len(q_arr), hist.shape[0]), dtype=np.float64)
    for c in range(hist.shape[0]):
        v_lo = np.searchsorted(cum[c], lo, side="right").astype(np.float64)
        v_hi = np.searchsorted(cum[c], hi, side="right").astype(np.float64)
        out[:, c] = v_lo + frac * (v_hi - v_lo)
    return out


class ImageHistogram:
    """Per-channel 256-bin pixel histogram of uint8 RGB frames; merges exactly."""

    def __init__(self, channels: int = 3) -> None:
        self.counts = np.zeros((channels, 256), dtype=np.int64)
        self.frames = 0

    def add(self, image: npt.ArrayLike) -> None:
        """Count the pixels of one (H, W, C) uint8 frame."""
        img = np.ascontiguousarray(image, dtype=np.uint8)
        if img.ndim == 2:
            img = img[..., None]
        for c in range(self.counts.shape[0]):
            # OpenCV's histogram is exact for uint8 and ~3.5x faster than a
            # strided numpy bincount (it dominated ingest's CPU at 640x480)
            hist = cv2.calcHist([img], [c], None, [256], [0, 256])
            self.counts[c] += hist.reshape(256).astype(np.int64)
        self.frames += 1

    @classmethod
    def from_counts(cls, counts: npt.ArrayLike, frames: int) -> ImageHistogram:
        """A histogram from stored (C, 256) counts and its frame count."""
        arr = np.asarray(counts, dtype=np.int64)
        out = cls(arr.shape[0])
        out.counts = arr.reshape(out.counts.shape).copy()
        out.frames = int(frames)
        return out

    def copy(self) -> ImageHistogram:
        """An independent copy."""
        return ImageHistogram.from_counts(self.counts, self.frames)

    def merge(self, other: ImageHistogram) -> None:
        """Add another histogram's counts (e.g. one episode's) into this one."""
        self.counts += other.counts
        self.frames += other.frames

    def stats(self) -> Stats:
        """Stats per channel in [0, 1], arrays shaped (C, 1, 1); count = frames."""
        if self.frames == 0:
            msg = "ImageHistogram.stats: no frames"
            raise ValueError(msg)
        values = np.arange(256, dtype=np.float64) / 255.0
        n = self.counts.sum(axis=1).astype(np.float64)
        mean = (self.counts * values).sum(axis=1) / n
        var = (self.counts * (values[None, :] - mean[:, None]) ** 2).sum(axis=1) / n
        nonzero = self.counts > 0
        lo = np.argmax(nonzero, axis=1)
        hi = 255 - np.argmax(nonzero[:, ::-1], axis=1)

        def shaped(a: NDArray) -> NDArray:
            return np.asarray(a, dtype=np.float64).reshape(-1, 1, 1)

        out: Stats = {
            "min": shaped(values[lo]),
            "max": shaped(values[hi]),
            "mean": shaped(mean),
            "std": shaped(np.sqrt(np.maximum(var, 0.0))),
            "count": np.array([self.frames], dtype=np.int64),
        }
        qs = histogram_quantiles(self.counts, QUANTILES.values()) / 255.0
        for i, name in enumerate(QUANTILES):
            out[name] = shaped(qs[i])
        return out


def pool_moments(episodes: Sequence[Mapping[str, NDArray]]) -> Stats:
    """Merge min, max, count, mean and std of several episodes exactly.

    >>> a, b = np.array([[1.0], [2.0]]), np.array([[4.0], [8.0], [9.0]])
    >>> m = pool_moments([numeric_stats(a), numeric_stats(b)])
    >>> full = np.concatenate([a, b])
    >>> bool(np.allclose(m["std"], full.std(axis=0))), int(m["count"][0])
    (True, 5)
    """
    if not episodes:
        msg = "pool_moments: no episodes"
        raise ValueError(msg)
    counts = np.array([int(np.asarray(e["count"]).reshape(-1)[0]) for e in episodes])
    total = int(counts.sum())
    means = np.stack([np.asarray(e["mean"], dtype=np.float64) for e in episodes])
    stds = np.stack([np.asarray(e["std"], dtype=np.float64) for e in episodes])
    w = (counts / total).reshape((-1,) + (1,) * (means.ndim - 1))
    mean = (w * means).sum(axis=0)
    var = (w * (stds**2 + (means - mean) ** 2)).sum(axis=0)
    return {
        "min": np.min(np.stack([np.asarray(e["min"]) for e in episodes]), axis=0),
        "max": np.max(np.stack([np.asarray(e["max"]) for e in episodes]), axis=0),
        "mean": mean,
        "std": np.sqrt(np.maximum(var, 0.0)),
        "count": np.array([total], dtype=np.int64),
    }


def aggregate_numeric(
    episodes: Sequence[Mapping[str, NDArray]], all_values: npt.ArrayLike
) -> Stats:
    """Dataset stats of a numeric feature: pooled moments + exact quantiles.

    ``all_values`` is the (N, n) concatenation of every frame (re-read from
    the parquet), from which the quantiles are taken exactly.
    """
    out = pool_moments(episodes)
    as_float = np.asarray(all_values, dtype=np.float64)
    if as_float.ndim == 1:
        as_float = as_float[:, None]
    # one contiguous row per component: np.quantile partitions along the last axis
    qs = np.quantile(np.ascontiguousarray(as_float.T), list(QUANTILES.values()), axis=1)
    for i, name in enumerate(QUANTILES):
        out[name] = qs[i]
    return out


def _numeric_column(data_files: Sequence[Path], key: str, cached: Sequence[Any] | None) -> NDArray:
    """One numeric column of the whole dataset, (N, n): the ``cached`` arrow chunks, or
    read back from every data file (one column at a time)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    chunks: list[Any] = list(cached or [])
    if cached is None:
        for path in data_files:
            try:
                table = pq.read_table(path, columns=[key], page_checksum_verification=True)
                chunks.append(table.column(key))
            except (pa.ArrowException, OSError) as err:
                problem = "; ".join(x.strip() for x in str(err).splitlines() if x.strip())
                msg = f"{path}: {key}: cannot read the column: {problem}"
                raise DatasetError(msg) from err
    col = pa.chunked_array([c for chunk in chunks for c in chunk.chunks]).combine_chunks()
    if pa.types.is_fixed_size_list(col.type):
        flat = np.asarray(col.flatten().to_numpy(zero_copy_only=False))
        return flat.reshape(len(col), -1)
    return np.asarray(col.to_numpy(zero_copy_only=False)).reshape(-1, 1)


def dataset_stats(
    features: Mapping[str, Feature],
    episode_stats: Sequence[Mapping[str, Stats]],
    data_files: Sequence[Path],
    histograms: Sequence[Mapping[str, ImageHistogram]],
    given: Mapping[str, Stats] | None = None,
    *,
    columns: Mapping[str, Sequence[Any]] | None = None,
) -> dict[str, Stats]:
    """``meta/stats.json`` of a dataset, exactly (see the module docstring).

    Numeric features: pooled moments of ``episode_stats`` and quantiles over
    every frame of ``data_files`` (read one column at a time, unless
    ``columns`` holds every numeric column's arrow chunks already); image/video
    features: the merged per-episode ``histograms`` (row i = episode i),
    unless ``given`` holds the feature's statistics.
    """
    out: dict[str, Stats] = {}
    for key, feat in features.items():
        if given is not None and key in given:
            out[key] = dict(given[key])
        elif feat.is_visual:
            merged = ImageHistogram()
            for row in histograms:
                merged.merge(row[key])
            out[key] = merged.stats()
        else:
            per_episode = [s[key] for s in episode_stats]
            cached = None if columns is None else columns.get(key, [])
            values = _numeric_column(data_files, key, cached)
            out[key] = aggregate_numeric(per_episode, values)
    return out


def stats_to_json(stats: Mapping[str, Mapping[str, NDArray]]) -> dict[str, dict[str, Any]]:
    """numpy arrays -> nested lists (bool/int/float kept as JSON types)."""
    return {
        key: {name: np.asarray(value).tolist() for name, value in feats.items()}
        for key, feats in stats.items()
    }


def write_stats(stats: Mapping[str, Mapping[str, NDArray]], path: str | Path) -> Path:
    """Write ``meta/stats.json``."""
    out = Path(path)
    write_json(out, stats_to_json(stats), indent=4)
    return out


def load_stats(path: str | Path) -> dict[str, Stats]:
    """Read ``meta/stats.json`` into arrays; ``{}`` when the file is absent."""
    p = Path(path)
    if not p.exists():
        return {}
    data = read_json_object(p, DatasetError, "stats file")
    out: dict[str, Stats] = {}
    for key, feats in data.items():
        if not isinstance(feats, dict):
            msg = f"{p}: {key}: expected an object of stats"
            raise DatasetError(msg)
        out[key] = {name: np.asarray(value) for name, value in feats.items()}
    return out

"""State-space coverage as data: visit counts per discrete cell and their summary.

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
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dockrl.datasets.spec.discretizer import Discretizer
from dockrl.errors import EvaluationError


def coverage_counts(index: ArrayLike, discretizer: Discretizer) -> NDArray[np.int64]:
    """Visits per cell, shaped ``discretizer.shape``, from flat state indices."""
    idx = np.asarray(index, dtype=np.int64).reshape(-1)
    if idx.size and (idx.min() < 0 or idx.max() >= discretizer.n_states):
        msg = f"coverage: state_index: values outside [0, {discretizer.n_states})"
        raise EvaluationError(msg)
    flat = np.bincount(idx, minlength=discretizer.n_states).astype(np.int64)
    return flat.reshape(discretizer.shape)


def _check(counts: NDArray[Any], discretizer: Discretizer) -> NDArray[np.int64]:
    arr = np.asarray(counts)
    if arr.shape != discretizer.shape:
        msg = f"coverage: counts: shape {arr.shape} does not match {discretizer.shape}"
        raise EvaluationError(msg)
    return arr.astype(np.int64)


def _marginal(counts: NDArray[np.int64], keep: tuple[int, ...]) -> NDArray[np.int64]:
    other = tuple(i for i in range(counts.ndim) if i not in keep)
    return np.asarray(counts.sum(axis=other), dtype=np.int64)


def coverage_summary(counts: ArrayLike, discretizer: Discretizer) -> dict[str, Any]:
    """JSON-ready figures: cells visited, fraction, frames, per-variable bin counts.

    ``pairs`` gives, for each pair of variables, the fraction of its 2-D
    projection's cells that were visited.
    """
    arr = _check(np.asarray(counts), discretizer)
    visited = int(np.count_nonzero(arr))
    names = discretizer.names
    per_var = {name: _marginal(arr, (j,)).tolist() for j, name in enumerate(names)}
    pairs = {}
    for a, b in itertools.combinations(range(len(names)), 2):
        proj = _marginal(arr, (a, b))
        pairs[f"{names[a]}/{names[b]}"] = round(float(np.count_nonzero(proj)) / proj.size, 6)
    return {
        "names": list(names),
        "shape": list(discretizer.shape),
        "n_states": discretizer.n_states,
        "n_frames": int(arr.sum()),
        "cells_visited": visited,
        "fraction_visited": round(visited / discretizer.n_states, 6),
        "per_variable": per_var,
        "absent_bin": list(discretizer.absent_bin),
        "pairs": pairs,
    }

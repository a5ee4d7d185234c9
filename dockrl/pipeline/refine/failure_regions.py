"""Where to ask for new demonstrations: failure regions of the workspace.

The refinement loop evaluates a policy from random start poses and collects
the starts whose episode failed (aborted or false positive). This module
clusters those failed starts on a coarse grid over the workspace, and samples
``k`` new start poses from the densest cells (jittered inside the cell,
seeded), so the tele-operator demonstrates the difficult cases. The control
arm draws the same number of starts uniformly over the workspace instead.

>>> ws = Workspace(names=("x", "y"), low=(0.0, 0.0), high=(1.0, 1.0))
>>> failed = np.array([[0.1, 0.1], [0.15, 0.12], [0.9, 0.9]])
>>> counts = failure_histogram(failed, ws, (2, 2))
>>> counts.tolist()
[[2, 0], [0, 1]]
>>> allocate(counts, 3)
{(0, 0): 2, (1, 1): 1}
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dockrl.errors import PipelineError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Workspace:
    """Axis-aligned box of start poses, one interval per pose component.

    ``names`` label the components (e.g. ``("x", "y", "yaw")``, metres and
    radians), ``low`` / ``high`` the bounds.
    """

    names: tuple[str, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]

    def __post_init__(self) -> None:
        if not (len(self.names) == len(self.low) == len(self.high)) or not self.names:
            msg = (
                f"workspace: names/low/high: need equal non-zero lengths, got "
                f"{len(self.names)}/{len(self.low)}/{len(self.high)}"
            )
            raise PipelineError(msg)
        for name, lo, hi in zip(self.names, self.low, self.high, strict=True):
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                msg = f"workspace: {name}: need finite low < high, got [{lo}, {hi}]"
                raise PipelineError(msg)

    @property
    def ndim(self) -> int:
        """Number of pose components."""
        return len(self.names)

    def sample_uniform(self, n: int, rng: np.random.Generator) -> FloatArray:
        """``n`` start poses drawn uniformly over the box, shape (n, ndim).

        >>> ws = Workspace(("x",), (0.0,), (2.0,))
        >>> s = ws.sample_uniform(4, np.random.default_rng(0))
        >>> s.shape, bool(((s >= 0) & (s <= 2)).all())
        ((4, 1), True)
        """
        low = np.asarray(self.low, dtype=np.float64)
        high = np.asarray(self.high, dtype=np.float64)
        return low + rng.random((n, self.ndim)) * (high - low)

    def to_dict(self) -> dict[str, list[str] | list[float]]:
        """JSON-able form (``from_dict`` inverts it)."""
        return {"names": list(self.names), "low": list(self.low), "high": list(self.high)}

    @classmethod
    def from_dict(cls, data: dict[str, Sequence[object]]) -> Workspace:
        """Inverse of :meth:`to_dict`."""
        try:
            names = tuple(str(v) for v in data["names"])
            low = tuple(float(v) for v in data["low"])  # type: ignore[arg-type]
            high = tuple(float(v) for v in data["high"])  # type: ignore[arg-type]
        except (KeyError, TypeError, ValueError) as err:
            msg = f"workspace: {err}: need names, low, high lists"
            raise PipelineError(msg) from err
        return cls(names, low, high)


def _as_points(
    points: NDArray[np.floating] | Sequence[Sequence[float]], ws: Workspace
) -> FloatArray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.size == 0:
        return np.zeros((0, ws.ndim), dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != ws.ndim:
        msg = f"failed starts: shape: need (n, {ws.ndim}) for {ws.names}, got {arr.shape}"
        raise PipelineError(msg)
    if not np.isfinite(arr).all():
        msg = "failed starts: values: need finite start poses"
        raise PipelineError(msg)
    return arr


def _check_cells(cells: Sequence[int], ws: Workspace) -> tuple[int, ...]:
    out = tuple(int(c) for c in cells)
    if len(out) != ws.ndim or any(c < 1 for c in out):
        msg = f"failure grid: cells: need {ws.ndim} positive counts for {ws.names}, got {out}"
        raise PipelineError(msg)
    return out


def cell_of(points: FloatArray, ws: Workspace, cells: tuple[int, ...]) -> NDArray[np.int64]:
    """Grid cell (one index per component) of each point; outside points clamp to the edge.

    >>> ws = Workspace(("x",), (0.0,), (1.0,))
    >>> cell_of(np.array([[0.0], [0.49], [0.5], [1.0], [7.0]]), ws, (2,)).ravel().tolist()
    [0, 0, 1, 1, 1]
    """
    low = np.asarray(ws.low)
    high = np.asarray(ws.high)
    n = np.asarray(cells)
    idx = np.floor((points - low) / (high - low) * n).astype(np.int64)
    out: NDArray[np.int64] = np.clip(idx, 0, n - 1)
    return out


def failure_histogram(
    failed_starts: NDArray[np.floating] | Sequence[Sequence[float]],
    ws: Workspace,
    cells: Sequence[int],
) -> NDArray[np.int64]:
    """Count failed start poses per cell of a coarse grid; shape ``cells``."""
    grid = _check_cells(cells, ws)
    pts = _as_points(failed_starts, ws)
    counts = np.zeros(grid, dtype=np.int64)
    if len(pts):
        np.add.at(counts, tuple(cell_of(pts, ws, grid).T), 1)
    return counts


def allocate(counts: NDArray[np.int64], k: int) -> dict[tuple[int, ...], int]:
    """Split ``k`` demonstrations over the failure cells, densest first.

    Proportional to the counts (largest remainder); ties go to the denser
    cell, then to the lower cell index, so the densest cells always get the
    demonstrations when ``k`` is smaller than the number of cells.

    >>> allocate(np.array([5, 1, 0, 3]), 2)
    {(0,): 1, (3,): 1}
    >>> allocate(np.array([0, 0]), 3)
    {}
    """
    if k < 0:
        msg = f"demos per iteration: need >= 0, got {k}"
        raise PipelineError(msg)
    flat = counts.ravel().astype(np.float64)
    total = flat.sum()
    if total == 0 or k == 0:
        return {}
    quota = flat / total * k
    base = np.floor(quota).astype(np.int64)
    rest = k - int(base.sum())
    # order: larger remainder, then denser, then lower index (stable lexsort)
    order = np.lexsort((np.arange(flat.size), -flat, -(quota - base)))
    order = order[flat[order] > 0]
    for j in order[:rest]:
        base[j] += 1
    ranked = np.lexsort((np.arange(flat.size), -flat))
    return {
        tuple(int(v) for v in np.unravel_index(j, counts.shape)): int(base[j])
        for j in ranked
        if base[j] > 0
    }


def target_starts(
    failed_starts: NDArray[np.floating] | Sequence[Sequence[float]],
    k: int,
    ws: Workspace,
    cells: Sequence[int],
    rng: np.random.Generator,
) -> FloatArray:
    """``k`` start poses in the most frequent failure regions, shape (k, ndim).

    Each demonstration allotted to a cell (:func:`allocate`) starts at a
    failed start in that cell chosen at random, jittered uniformly by up to
    half a cell width per component and clipped to the cell. Without any
    failure the starts fall back to uniform over the workspace.
    """
    grid = _check_cells(cells, ws)
    pts = _as_points(failed_starts, ws)
    counts = failure_histogram(pts, ws, grid)
    plan = allocate(counts, k)
    if not plan:
        return ws.sample_uniform(k, rng)
    low = np.asarray(ws.low)
    width = (np.asarray(ws.high) - low) / np.asarray(grid)
    point_cells = cell_of(pts, ws, grid)
    out: list[FloatArray] = []
    for cell, n in plan.items():
        members = pts[(point_cells == np.asarray(cell)).all(axis=1)]
        cell_lo = low + np.asarray(cell) * width
        picks = members[rng.integers(0, len(members), size=n)]
        jitter = (rng.random((n, ws.ndim)) - 0.5) * width
        out.append(np.clip(picks + jitter, cell_lo, cell_lo + width))
    return np.concatenate(out, axis=0)

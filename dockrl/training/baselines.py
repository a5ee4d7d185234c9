"""Tabular behaviour cloning: the majority teacher action per visited cell.

States the teacher never visited take the action of the nearest visited
cell (Euclidean distance in bin coordinates; ties go to the lowest state
index), and ties between actions go to the lowest action index.

>>> from dockrl.training.demos import Demonstration
>>> demo = Demonstration(np.array([[0, 0], [0, 1]]), np.array([3, 0]), np.array([0.0, 1.0]))
>>> bc = TabularBC((3, 3), 4).fit([demo])
>>> bc.act([0, 0]), bc.act([2, 2])
(3, 0)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dockrl.errors import TrainingError
from dockrl.training.activation import _check_bins, _strides
from dockrl.training.demos import Demonstration, check_demos
from dockrl.training.selection import select_actions

FloatArray = NDArray[np.float64]


class TabularBC:
    """Counts of teacher actions per state, ``counts[actions, states]``."""

    algorithm = "bc"

    def __init__(
        self, shape: Sequence[int], n_actions: int, counts: FloatArray | None = None
    ) -> None:
        self.shape = tuple(int(v) for v in shape)
        self.n_states = int(np.prod(self.shape))
        self.n_actions = int(n_actions)
        if counts is None:
            self.weights: FloatArray = np.zeros((self.n_actions, self.n_states))
        else:
            c = np.asarray(counts, dtype=np.float64)
            if c.shape != (self.n_actions, self.n_states):
                msg = f"bc: counts: expected shape {(self.n_actions, self.n_states)}, got {c.shape}"
                raise TrainingError(msg)
            self.weights = c
        self._strides = _strides(self.shape)
        self._visited: NDArray[np.int64] | None = None

    def fit(self, demos: Sequence[Demonstration]) -> TabularBC:
        """Count the teacher's actions per state."""
        check_demos(demos, self.shape, self.n_actions)
        for d in demos:
            np.add.at(self.weights, (d.actions, d.bins @ self._strides), 1.0)
        self._visited = None
        return self

    def _nearest(self, bins: NDArray[np.int64]) -> int:
        if self._visited is None:
            self._visited = np.flatnonzero(self.weights.sum(axis=0) > 0).astype(np.int64)
        if self._visited.size == 0:
            msg = "bc: counts: no visited state (fit on at least one demonstration)"
            raise TrainingError(msg)
        flat = int(bins @ self._strides)
        if self.weights[:, flat].any():
            return flat
        cells = np.stack(np.unravel_index(self._visited, self.shape), axis=-1)
        d2 = ((cells - bins) ** 2).sum(axis=1)
        return int(self._visited[int(np.argmin(d2))])

    def q_values(self, bins: ArrayLike) -> FloatArray:
        """Teacher action counts at the state (or at its nearest visited state)."""
        b = _check_bins(bins, self.shape).reshape(-1)
        out: FloatArray = self.weights[:, self._nearest(b)].copy()
        return out

    def act(
        self, bins: ArrayLike, greedy: bool = True, rng: np.random.Generator | None = None
    ) -> int:
        """Majority action (greedy) or an action drawn in proportion to the counts."""
        counts = self.q_values(bins)
        if greedy:
            return int(select_actions(counts, greedy=True, beta=1.0, rng=None))
        gen = rng if rng is not None else np.random.default_rng()
        return int(gen.choice(self.n_actions, p=counts / counts.sum()))

    def hyperparameters(self) -> dict[str, Any]:
        return {}

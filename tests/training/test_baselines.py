"""Tabular behaviour cloning: majority per cell, nearest visited cell elsewhere."""

from __future__ import annotations

import numpy as np
import pytest

from dockrl.errors import TrainingError
from dockrl.training.baselines import TabularBC
from dockrl.training.demos import Demonstration


def test_majority_and_nearest() -> None:
    demos = [
        Demonstration(np.array([[0, 0], [4, 4]]), np.array([1, 2]), np.array([0.0, 1.0])),
        Demonstration(np.array([[0, 0]]), np.array([1]), np.array([1.0])),
        Demonstration(np.array([[0, 0]]), np.array([3]), np.array([1.0])),
    ]
    bc = TabularBC((5, 5), 4).fit(demos)
    assert bc.act([0, 0]) == 1  # 2 votes for 1, one for 3
    assert bc.act([1, 1]) == 1  # nearest visited cell (0, 0)
    assert bc.act([4, 3]) == 2  # nearest visited cell (4, 4)
    np.testing.assert_array_equal(bc.q_values([0, 0]), [0, 2, 0, 1])
    rng = np.random.default_rng(0)
    draws = [bc.act([0, 0], greedy=False, rng=rng) for _ in range(300)]
    assert set(draws) == {1, 3}


def test_ties_go_to_lowest_index() -> None:
    demos = [Demonstration(np.array([[2, 2], [2, 2]]), np.array([3, 0]), np.array([0.0, 1.0]))]
    bc = TabularBC((5, 5), 4).fit(demos)
    assert bc.act([2, 2]) == 0
    # (1, 2) and (3, 2) are equally near two visited cells: lowest state index wins
    two = [Demonstration(np.array([[0, 2], [2, 2]]), np.array([2, 3]), np.array([0.0, 1.0]))]
    assert TabularBC((5, 5), 4).fit(two).act([1, 2]) == 2


def test_errors() -> None:
    with pytest.raises(TrainingError, match="no visited state"):
        TabularBC((3,), 2).act([0])
    with pytest.raises(TrainingError, match="counts: expected shape"):
        TabularBC((3,), 2, np.zeros((2, 4)))

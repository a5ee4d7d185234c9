"""Demonstrations: validation and grouping of flat dataset columns."""

from __future__ import annotations

import numpy as np
import pytest

from dockrl.errors import TrainingError
from dockrl.training.demos import Demonstration, check_demos, demos_from_columns


def test_grouping_keeps_frame_order() -> None:
    demos = demos_from_columns(
        [2, 0, 2, 0], [[5, 1], [0, 0], [6, 1], [1, 0]], [[1], [0], [1], [0]], [0, 0, 1, 1]
    )
    assert [d.episode_index for d in demos] == [0, 2]
    np.testing.assert_array_equal(demos[1].bins, [[5, 1], [6, 1]])
    assert demos[0].reached_goal and demos[1].reached_goal


def test_errors() -> None:
    with pytest.raises(TrainingError, match="frames: need equal non-zero lengths"):
        Demonstration(np.array([[0]]), np.array([0, 1]), np.array([0.0]))
    with pytest.raises(TrainingError, match="state_bins: expected int"):
        Demonstration(np.array([[0.5]]), np.array([0]), np.array([0.0]))
    with pytest.raises(TrainingError, match=r"next.reward: non-finite"):
        Demonstration(np.array([[0]]), np.array([0]), np.array([np.nan]))
    with pytest.raises(TrainingError, match="columns: lengths differ"):
        demos_from_columns([0, 0], [[0]], [[0]], [0.0])
    with pytest.raises(TrainingError, match="action_index: expected one value"):
        demos_from_columns([0], [[0]], [[0, 1]], [0.0])
    d = Demonstration(np.array([[0, 0]]), np.array([0]), np.array([1.0]), 3)
    with pytest.raises(TrainingError, match=r"episode 3: observation.state_bins: 2 variables"):
        check_demos([d], (4,), 2)

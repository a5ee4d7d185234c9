"""Online SARSA fine-tuning in an environment."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from dockrl.errors import TrainingError
from dockrl.evaluation.envs.gridworld import GridWorld, GridWorldEnv, evaluate_q
from dockrl.training.activation import GaussianActivation, SingleActivation
from dockrl.training.demos import Demonstration
from dockrl.training.online import fine_tune
from dockrl.training.sarsa import SupervisedSarsa


class ChainEnv:
    """0 -> 1 -> 2 -> goal with a single action."""

    def reset(self, *, seed: int | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        self.s = 0
        return np.array([0.0]), {}

    def step(self, a: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.s += 1
        done = self.s == 3
        return np.array([float(min(self.s, 2))]), float(done), done, False, {}


class IntBins:
    def digitize(self, states: Any) -> np.ndarray:
        return np.rint(np.asarray(states)).astype(np.int64)


def test_online_episode_equals_supervised_replay_of_same_path() -> None:
    online = SupervisedSarsa(3, 1, SingleActivation((3,)))
    report = fine_tune(online, ChainEnv(), IntBins(), episodes=3, seed=0)
    offline = SupervisedSarsa(3, 1, SingleActivation((3,)))
    demo = Demonstration(np.array([[0], [1], [2]]), np.zeros(3, dtype=np.int64), [0, 0, 1.0])
    offline.fit([demo], trials=3)
    np.testing.assert_allclose(online.weights, offline.weights)
    assert report.steps == [3, 3, 3] and report.successes == 3 and report.updates == 9


def test_fine_tuning_improves_an_untrained_policy() -> None:
    world = GridWorld(size=5, goal=(4, 4))
    env = GridWorldEnv(size=5, goal=(4, 4), max_steps=500)
    learner = SupervisedSarsa(25, 4, GaussianActivation((5, 5), 0.85), beta=50.0)
    starts = world.random_starts(200, np.random.default_rng(0))
    before = evaluate_q(learner.q_table(), world, starts, mode="greedy-random", max_steps=500)
    report = fine_tune(learner, env, IntBins(), episodes=150, seed=1, max_steps=500)
    after = evaluate_q(learner.q_table(), world, starts, mode="greedy-random", max_steps=500)
    assert report.successes > 100
    assert after.steps.mean() < 0.5 * before.steps.mean()


def test_errors() -> None:
    with pytest.raises(TrainingError, match="episodes / max_steps"):
        fine_tune(SupervisedSarsa(3, 1, SingleActivation((3,))), ChainEnv(), IntBins(), -1)

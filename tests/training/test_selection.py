"""Tests of dockrl.training.selection: the one action-selection module."""

from __future__ import annotations

import numpy as np
import pytest

from dockrl.errors import EvaluationError
from dockrl.training.selection import (
    SELECTIONS,
    action_probs,
    greedy_random,
    select_action,
    select_actions,
)


class TablePolicy:
    """A policy over one state with fixed net activations (and the learner's rules)."""

    def __init__(self, q: np.ndarray, beta: float) -> None:
        self.q, self.beta = q, beta

    def q_values(self, state: np.ndarray) -> np.ndarray:
        return self.q

    def act(self, state: np.ndarray, *, greedy: bool = True, rng=None) -> int:
        return int(select_actions(self.q[None], greedy=greedy, beta=self.beta, rng=rng)[0])


def test_one_list_of_modes_everywhere() -> None:
    from dockrl.commands.choices import SELECTION_CHOICES
    from dockrl.evaluation import rollouts
    from dockrl.evaluation.envs import gridworld

    assert SELECTIONS == ("greedy-random", "greedy", "softmax")
    assert list(SELECTIONS) == SELECTION_CHOICES
    assert rollouts.check_selection is gridworld.action_probs.__globals__["check_selection"]


@pytest.mark.parametrize("mode", SELECTIONS)
def test_per_policy_picks_follow_the_table_probabilities(mode: str) -> None:
    # two implementations of each mode: one action at a time (rollouts) and the
    # whole-table probabilities (grid world) must agree
    q = np.array([0.30, 0.30, 0.299, 0.0])
    probs = action_probs(q[:, None], mode, 500.0)[:, 0]
    rng = np.random.default_rng(3)
    policy = TablePolicy(q, 500.0)
    picks = [select_action(policy, np.zeros(1), mode, rng) for _ in range(6000)]
    freq = np.bincount(picks, minlength=4) / len(picks)
    np.testing.assert_allclose(freq, probs, atol=0.025)


def test_greedy_random_draws_only_on_a_tie() -> None:
    rng = np.random.default_rng(0)
    before = rng.bit_generator.state
    assert greedy_random([0.1, 0.5, 0.2], rng) == 1
    assert rng.bit_generator.state == before  # no tie, no random number used
    picks = [greedy_random([0.5, 0.1, 0.5], rng) for _ in range(2000)]
    assert set(picks) == {0, 2} and 0.45 < picks.count(0) / 2000 < 0.55


def test_unknown_mode_names_the_field() -> None:
    with pytest.raises(EvaluationError, match=r"^gridworld: mode: expected one of"):
        action_probs(np.zeros((2, 1)), "epsilon-greedy", 1.0)

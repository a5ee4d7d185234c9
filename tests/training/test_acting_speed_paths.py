"""The one-state fast paths acting uses (bench/task_eval.py) give the array paths' results."""

from __future__ import annotations

import numpy as np
import pytest

from dockrl.datasets.spec.discretizer import Discretizer, load_preset
from dockrl.errors import PolicyError, SpecError
from dockrl.training.activation import GaussianActivation
from dockrl.training.policy import Policy
from dockrl.training.sarsa import SupervisedSarsa
from dockrl.training.selection import greedy_random

SPEC = {
    "variables": [
        {"name": "a", "range": [-1.0, 1.0], "bins": 7, "absent": True},
        {"name": "b", "range": [0, 4], "integer": True},
        {"name": "c", "range": [0.0, 10.0], "bins": [0.0, 1.0, 5.0, 10.0], "out_of_range": "drop"},
    ]
}


def test_digitize_one_matches_digitize_in_and_out_of_range_and_absent() -> None:
    disc = Discretizer.from_dict(SPEC)
    rng = np.random.default_rng(0)
    states = rng.uniform([-1.5, -1.0, -2.0], [1.5, 5.0, 12.0], size=(500, 3))
    states[::7, 0] = np.nan
    states[3, :] = [1.0, 4.0, 10.0]  # the upper edges
    states[4, :] = [-1.0, -0.5, 0.0]  # the lower edges
    expected = disc.digitize(states)
    got = np.array([disc.digitize_one(s) for s in states])
    np.testing.assert_array_equal(got, expected)
    assert disc.digitize_one([0.0, 2.0, 3.0]) == tuple(disc.digitize(np.array([0.0, 2.0, 3.0])))


def test_digitize_one_raises_what_digitize_raises() -> None:
    disc = Discretizer.from_dict(SPEC)
    with pytest.raises(SpecError, match=r"b: NaN but the variable has no absent value"):
        disc.digitize_one([0.0, np.nan, 1.0])
    with pytest.raises(SpecError, match=r"states: last axis must have 3 values"):
        disc.digitize_one([0.0, 1.0])


def _policy() -> Policy:
    disc = load_preset("dock-forward").discretizer
    act = GaussianActivation(disc.shape, 0.85, absent_bin=disc.absent_bin)
    model = SupervisedSarsa(act.n_states, 6, act)
    model.weights[:] = np.random.default_rng(1).normal(size=model.weights.shape)
    return Policy(model, disc.to_dict(), ["F", "B", "L", "R", "TL", "TR"])


def test_memoized_q_values_are_the_models_and_follow_new_weights() -> None:
    pol = _policy()
    states = [[30.0, 0.5, 0.1], [30.0, 0.5, 0.1], [15.0, -7.0, 0.3], [np.nan] * 3, [50.0, 9, 1]]
    for s in states:
        expected = pol.model.q_values(pol.bins(s))
        np.testing.assert_array_equal(pol.q_values(s), expected)
    q = pol.q_values(states[0])
    assert not q.flags.writeable
    pol.model.weights = pol.model.weights * 2.0  # a new weights array: the memo starts over
    np.testing.assert_array_equal(pol.q_values(states[0]), 2.0 * q)
    with pytest.raises(PolicyError, match=r"policy: state: discretizer: states: last axis"):
        pol.q_values([1.0, 2.0])


def test_greedy_random_draws_only_on_ties() -> None:
    rng = np.random.default_rng(5)
    assert greedy_random(np.array([0.0, 3.0, 1.0]), rng) == 1
    state = rng.bit_generator.state
    greedy_random([0.0, 3.0, 1.0], rng)
    assert rng.bit_generator.state == state  # no tie: no draw
    picks = {greedy_random([1.0, 0.0, 1.0, 1.0], rng) for _ in range(60)}
    assert picks == {0, 2, 3}

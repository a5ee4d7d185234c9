"""SARSA(λ): λ = 0 is plain supervised SARSA; traces speed up propagation."""

from __future__ import annotations

import numpy as np
import pytest

from dockrl.errors import TrainingError
from dockrl.training.activation import GaussianActivation, SingleActivation
from dockrl.training.demos import Demonstration
from dockrl.training.sarsa import SupervisedSarsa
from dockrl.training.sarsa_lambda import SarsaLambda


def long_chain(n: int = 10) -> Demonstration:
    rewards = np.zeros(n)
    rewards[-1] = 1.0
    return Demonstration(np.arange(n).reshape(-1, 1), np.zeros(n, dtype=np.int64), rewards)


def test_lambda_zero_equals_sarsa() -> None:
    act = GaussianActivation((10,), 0.85)
    a = SupervisedSarsa(10, 1, act)
    b = SarsaLambda(10, 1, act, lam=0.0)
    a.fit([long_chain()], trials=7)
    b.fit([long_chain()], trials=7)
    np.testing.assert_allclose(a.weights, b.weights, atol=1e-15)


def test_traces_reach_the_start_in_one_trial() -> None:
    plain = SupervisedSarsa(10, 1, SingleActivation((10,)))
    traced = SarsaLambda(10, 1, SingleActivation((10,)), lam=1.0)
    plain.fit([long_chain()], trials=1)
    traced.fit([long_chain()], trials=1)
    assert plain.weights[0, 0] == 0.0
    # with lambda = 1 the reward reaches every visited state: 0.5 * 0.65^(9 - k)
    np.testing.assert_allclose(traced.weights[0], 0.5 * 0.65 ** np.arange(9, -1, -1))


def test_converges_to_same_values() -> None:
    traced = SarsaLambda(10, 1, SingleActivation((10,)), lam=0.9)
    traced.fit([long_chain()], trials=200)
    np.testing.assert_allclose(traced.weights[0], 0.65 ** np.arange(9, -1, -1), atol=1e-6)


def test_errors() -> None:
    with pytest.raises(TrainingError, match="lambda"):
        SarsaLambda(3, 1, SingleActivation((3,)), lam=1.5)
    with pytest.raises(TrainingError, match="trace_tol"):
        SarsaLambda(3, 1, SingleActivation((3,)), trace_tol=0.0)

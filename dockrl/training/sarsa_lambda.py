"""SARSA(λ): supervised SARSA with accumulating eligibility traces (paper Section 7).

The trace of a state-action pair decays by ``gamma * lam`` per step and
grows by the state activation when the pair is used; every update moves all
traced weights, ``W += epsilon * delta * e``, with the paper's modified TD
error (Eq. 6). Traces are reset at the start of each trial and dropped once
their factor falls below ``trace_tol`` (so one step costs O(kernel x
horizon), horizon = log(trace_tol) / log(gamma * lam)). ``lam = 0`` is
:class:`~dockrl.training.sarsa.SupervisedSarsa` exactly.

>>> import numpy as np
>>> from dockrl.training.activation import SingleActivation
>>> from dockrl.training.demos import Demonstration
>>> m = SarsaLambda(3, 1, SingleActivation((3,)), lam=1.0)
>>> demo = Demonstration(np.array([[0], [1]]), np.array([0, 0]), np.array([0.0, 1.0]))
>>> _ = m.fit([demo], trials=1)
>>> m.weights.round(4).tolist()  # the reward reaches state 0 in one trial: 0.5 * 1 * 0.65
[[0.325, 0.5, 0.0]]
"""

from __future__ import annotations

import math
from typing import Any

from dockrl.errors import TrainingError
from dockrl.training.activation import Activation
from dockrl.training.demos import Demonstration
from dockrl.training.hyperparameters import BETA, EPSILON, GAMMA, LAMBDA
from dockrl.training.sarsa import FloatArray, IntArray, SupervisedSarsa, td_error


class SarsaLambda(SupervisedSarsa):
    """Supervised SARSA with eligibility traces, same interface as the parent."""

    algorithm = "sarsa-lambda"

    def __init__(
        self,
        n_states: int,
        n_actions: int,
        activation: Activation,
        gamma: float = GAMMA,
        epsilon: float = EPSILON,
        beta: float = BETA,
        weights: FloatArray | None = None,
        lam: float = LAMBDA,
        trace_tol: float = 1e-6,
    ) -> None:
        super().__init__(n_states, n_actions, activation, gamma, epsilon, beta, weights)
        if not 0.0 <= lam <= 1.0:
            msg = f"training: lambda: need 0 <= lambda <= 1, got {lam}"
            raise TrainingError(msg)
        if not 0.0 < trace_tol < 1.0:
            msg = f"training: trace_tol: need 0 < trace_tol < 1, got {trace_tol}"
            raise TrainingError(msg)
        self.lam = float(lam)
        self.trace_tol = float(trace_tol)

    def horizon(self) -> int:
        """How many past steps a trace reaches before it is dropped.

        >>> from dockrl.training.activation import SingleActivation
        >>> SarsaLambda(1, 1, SingleActivation((1,)), lam=0.0).horizon()
        1
        """
        decay = self.gamma * self.lam
        if decay <= 0.0:
            return 1
        if decay >= 1.0:
            return 1 << 30
        return 1 + math.ceil(math.log(self.trace_tol) / math.log(decay))

    def _replay(
        self, demo: Demonstration, enc: list[tuple[IntArray, FloatArray]]
    ) -> tuple[int, float]:
        W = self.weights
        actions = demo.actions.tolist()
        rewards = demo.rewards.tolist()
        T = len(actions)
        decay = self.gamma * self.lam
        horizon = self.horizon()
        total = 0.0
        for t in range(T):
            idx, w = enc[t]
            a = actions[t]
            q = float(W[a][idx] @ w)
            r = rewards[t]
            q_next = None
            if r == 0.0 and t + 1 < T:
                nidx, nw = enc[t + 1]
                q_next = float(W[actions[t + 1]][nidx] @ nw)
            delta = td_error(q, r, q_next, self.gamma)
            step = self.epsilon * delta
            factor = 1.0
            for tau in range(t, max(-1, t - horizon), -1):
                tidx, tw = enc[tau]
                W[actions[tau]][tidx] += step * factor * tw
                factor *= decay
                if factor == 0.0:
                    break
            total += abs(delta)
        return T, total

    def hyperparameters(self) -> dict[str, Any]:
        out = super().hyperparameters()
        out.update({"lambda": self.lam, "trace_tol": self.trace_tol})
        return out

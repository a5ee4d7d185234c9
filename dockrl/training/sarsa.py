"""Supervised SARSA (paper Section 3, Eqs. 1-8).

The network is a weight matrix ``W[actions, states]`` (dense float64,
starting at 0). With state activation ``s`` (one-hot or Gaussian, see
:mod:`dockrl.training.activation`) the net activation of action unit *i* is
``h_i = sum_l W[i, l] s_l`` (Eq. 1) and ``Q(s, a) = h_a`` (Eq. 4). The
prediction error is the paper's modified TD error (Eq. 6)::

    delta = gamma * Q(s', a') - Q(s, a)   while r == 0
    delta = r - Q(s, a)                    when r != 0 (the goal, r = 1)

and the update ``Delta W[i, l] = epsilon * delta * a_i * s_l`` (Eq. 7) only
touches the row of the executed action and the active states, so one update
costs O(kernel). In *supervised* replay ``a'`` is the teacher's next action.
A demonstration that ends without reward bootstraps from a terminal value 0
(``delta = -Q(s, a)`` on its last frame).

Action selection is the softmax of Eq. 3 with ``beta`` (computed as
``exp(beta * (h - max h))`` so beta = 500 does not overflow); greedy
selection takes the largest ``h``, ties going to the lowest action index.

>>> from dockrl.training.activation import SingleActivation
>>> from dockrl.training.demos import Demonstration
>>> m = SupervisedSarsa(3, 2, SingleActivation((3,)))
>>> demo = Demonstration(np.array([[0], [1]]), np.array([1, 1]), np.array([0.0, 1.0]))
>>> _ = m.fit([demo], trials=1)
>>> m.weights.tolist()  # W[1, 1] = 0.5 * (1 - 0); W[1, 0] saw Q(s', a') = 0 before that
[[0.0, 0.0, 0.0], [0.0, 0.5, 0.0]]
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dockrl.errors import TrainingError
from dockrl.training.activation import Activation
from dockrl.training.demos import Demonstration, check_demos
from dockrl.training.hyperparameters import BETA, EPSILON, GAMMA, TRIALS
from dockrl.training.selection import select_actions

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: Replay orders of the demonstrations over the trials.
ORDERS = ("cyclic", "shuffled")


def td_error(q_sa: float, reward: float, q_next: float | None, gamma: float) -> float:
    """The paper's modified TD error (Eq. 6), the one implementation every learner uses.

    ``delta = reward - Q(s, a)`` on a rewarded step (no bootstrap at the goal),
    else ``gamma * Q(s', a') - Q(s, a)``; ``q_next=None`` marks a terminal
    step without reward (its value is 0).

    >>> td_error(0.2, 0.0, 0.5, 0.65), td_error(0.2, 1.0, 0.5, 0.65), td_error(0.2, 0.0, None, 0.65)
    (0.125, 0.8, -0.2)
    """
    if reward != 0.0:
        return reward - q_sa
    if q_next is None:
        return -q_sa
    return gamma * q_next - q_sa


def trial_order(n_demos: int, trials: int, order: str, seed: int | None) -> IntArray:
    """Which demonstration each trial replays.

    ``cyclic`` replays 0, 1, ..., n-1, 0, 1, ... (the paper); ``shuffled``
    replays a fresh random permutation of all episodes in every cycle.

    >>> trial_order(3, 7, "cyclic", None).tolist()
    [0, 1, 2, 0, 1, 2, 0]
    >>> sorted(trial_order(3, 6, "shuffled", 0).tolist())
    [0, 0, 1, 1, 2, 2]
    """
    if order not in ORDERS:
        msg = f"training: order: expected one of {list(ORDERS)}, got {order!r}"
        raise TrainingError(msg)
    if trials < 0:
        msg = f"training: trials: need >= 0, got {trials}"
        raise TrainingError(msg)
    cycles = -(-trials // n_demos) if n_demos else 0
    if order == "cyclic":
        return np.tile(np.arange(n_demos, dtype=np.int64), cycles)[:trials]
    rng = np.random.default_rng(seed)
    perms = [rng.permutation(n_demos) for _ in range(cycles)]
    flat = np.concatenate(perms) if perms else np.zeros(0, dtype=np.int64)
    return flat.astype(np.int64)[:trials]


@dataclass
class FitReport:
    """What :meth:`SupervisedSarsa.fit` did: trials, updates and mean |delta| per trial."""

    trials: int
    updates: int
    mean_abs_delta: list[float] = field(default_factory=list)


def check_hyperparameters(gamma: float, epsilon: float, beta: float) -> None:
    """Raise :class:`TrainingError` for out-of-range hyperparameters."""
    if not 0.0 <= gamma <= 1.0:
        msg = f"training: gamma: need 0 <= gamma <= 1, got {gamma}"
        raise TrainingError(msg)
    if not 0.0 < epsilon <= 1.0:
        msg = f"training: epsilon: need 0 < epsilon <= 1, got {epsilon}"
        raise TrainingError(msg)
    if not (np.isfinite(beta) and beta > 0):
        msg = f"training: beta: need a finite value > 0, got {beta}"
        raise TrainingError(msg)


class SupervisedSarsa:
    """SARSA over a (possibly Gaussian) state activation, trained by demo replay."""

    algorithm = "sarsa"

    def __init__(
        self,
        n_states: int,
        n_actions: int,
        activation: Activation,
        gamma: float = GAMMA,
        epsilon: float = EPSILON,
        beta: float = BETA,
        weights: FloatArray | None = None,
    ) -> None:
        if activation.n_states != n_states:
            msg = f"training: n_states: {n_states} but the activation covers {activation.n_states}"
            raise TrainingError(msg)
        if n_actions < 1:
            msg = f"training: n_actions: need >= 1, got {n_actions}"
            raise TrainingError(msg)
        check_hyperparameters(gamma, epsilon, beta)
        self.n_states = n_states
        self.n_actions = n_actions
        self.activation = activation
        self.gamma = float(gamma)
        self.epsilon = float(epsilon)
        self.beta = float(beta)
        if weights is None:
            self.weights: FloatArray = np.zeros((n_actions, n_states))
        else:
            w = np.asarray(weights, dtype=np.float64)
            if w.shape != (n_actions, n_states):
                msg = f"training: weights: expected shape {(n_actions, n_states)}, got {w.shape}"
                raise TrainingError(msg)
            self.weights = np.ascontiguousarray(w)

    # --- values and actions --------------------------------------------------
    def q_values(self, bins: ArrayLike) -> FloatArray:
        """Net activations ``h`` (Eq. 1) of all action units for one state."""
        idx, w = self.activation.sparse(bins)
        out: FloatArray = self.weights[:, idx] @ w
        return out

    def q_batch(self, bins: ArrayLike) -> FloatArray:
        """``h`` for states ``(B, n)`` as ``(B, A)``."""
        idx, w = self.activation.sparse_batch(bins)
        out: FloatArray = np.einsum("abk,bk->ba", self.weights[:, idx], w)
        return out

    def q_table(self, chunk: int = 65536) -> FloatArray:
        """``h`` for every state, ``(A, n_states)`` (row-major state order)."""
        grids = np.indices(self.activation.shape).reshape(len(self.activation.shape), -1).T
        out = np.empty((self.n_actions, self.n_states))
        for start in range(0, self.n_states, chunk):
            out[:, start : start + chunk] = self.q_batch(grids[start : start + chunk]).T
        return out

    def act(
        self, bins: ArrayLike, greedy: bool = True, rng: np.random.Generator | None = None
    ) -> int:
        """One action for one state: greedy (lowest index on ties) or softmax (Eq. 3)."""
        h = self.q_values(bins)
        return int(select_actions(h, greedy=greedy, beta=self.beta, rng=rng))

    # --- learning ------------------------------------------------------------
    def td_error(self, q_sa: float, reward: float, q_next: float | None) -> float:
        """Eq. 6; ``q_next=None`` marks a terminal frame without reward (value 0).

        >>> from dockrl.training.activation import SingleActivation
        >>> m = SupervisedSarsa(1, 1, SingleActivation((1,)))
        >>> m.td_error(0.2, 0.0, 0.5), m.td_error(0.2, 1.0, 0.5)
        (0.125, 0.8)
        """
        return td_error(q_sa, reward, q_next, self.gamma)

    def update(self, action: int, idx: IntArray, w: FloatArray, delta: float) -> None:
        """Eq. 7 on the row of ``action``: ``W[a, idx] += epsilon * delta * w``."""
        row = self.weights[action]
        row[idx] += self.epsilon * delta * w

    def _encode(self, demo: Demonstration) -> list[tuple[IntArray, FloatArray]]:
        return [self.activation.sparse(b) for b in demo.bins]

    def _replay(
        self, demo: Demonstration, enc: list[tuple[IntArray, FloatArray]]
    ) -> tuple[int, float]:
        """One supervised trial over ``demo``; returns (updates, sum |delta|)."""
        W = self.weights
        actions = demo.actions.tolist()
        rewards = demo.rewards.tolist()
        T = len(actions)
        total = 0.0
        for t in range(T):
            idx, w = enc[t]
            a = actions[t]
            row = W[a]
            q = float(row[idx] @ w)
            r = rewards[t]
            q_next = None
            if r == 0.0 and t + 1 < T:
                nidx, nw = enc[t + 1]
                q_next = float(W[actions[t + 1]][nidx] @ nw)
            delta = td_error(q, r, q_next, self.gamma)
            row[idx] += self.epsilon * delta * w
            total += abs(delta)
        return T, total

    def fit(
        self,
        demos: Sequence[Demonstration],
        trials: int = TRIALS,
        order: str = "cyclic",
        seed: int | None = None,
        callback: Callable[[int, int], Any] | None = None,
    ) -> FitReport:
        """Replay demonstrations for ``trials`` trials (one episode per trial).

        ``callback(trial, trials)`` is called after every trial (progress).
        """
        check_demos(demos, self.activation.shape, self.n_actions)
        plan = trial_order(len(demos), trials, order, seed)
        encoded = [self._encode(d) for d in demos]
        report = FitReport(trials=trials, updates=0)
        for t, k in enumerate(plan.tolist()):
            n, total = self._replay(demos[k], encoded[k])
            report.updates += n
            report.mean_abs_delta.append(total / n)
            if callback is not None:
                callback(t + 1, trials)
        return report

    def hyperparameters(self) -> dict[str, Any]:
        return {"gamma": self.gamma, "epsilon": self.epsilon, "beta": self.beta}

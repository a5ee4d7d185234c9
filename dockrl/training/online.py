"""Online SARSA fine-tuning in an environment (softmax exploration).

Takes any gymnasium-like env (``reset(seed=...) -> (obs, info)``,
``step(a) -> (obs, reward, terminated, truncated, info)``) whose action
indices are the learner's, and a discretizer (anything with
``digitize(states) -> bins``, e.g. :class:`dockrl.datasets.spec.discretizer.Discretizer`).
The learner chooses both ``a`` and ``a'`` by the softmax of Eq. 3 (or
greedily) and updates with the paper's modified TD error (Eq. 6); a
terminal step without reward bootstraps from 0; a truncated step
bootstraps from ``Q(s', a')``. Nothing here imports a simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dockrl.errors import TrainingError
from dockrl.training.sarsa import SupervisedSarsa, td_error


class Digitizer(Protocol):
    def digitize(self, states: ArrayLike) -> NDArray[np.int64]: ...


@dataclass
class OnlineReport:
    """Per-episode steps and returns of a fine-tuning run."""

    steps: list[int] = field(default_factory=list)
    returns: list[float] = field(default_factory=list)
    successes: int = 0
    updates: int = 0


def fine_tune(
    learner: SupervisedSarsa,
    env: Any,
    discretizer: Digitizer,
    episodes: int,
    *,
    max_steps: int = 1000,
    seed: int | None = None,
    greedy: bool = False,
) -> OnlineReport:
    """Run ``episodes`` episodes of on-policy SARSA in ``env``, updating ``learner`` in place."""
    if episodes < 0 or max_steps < 1:
        msg = f"online: episodes / max_steps: need >= 0 and >= 1, got {episodes}, {max_steps}"
        raise TrainingError(msg)
    rng = np.random.default_rng(seed)
    act = learner.activation
    report = OnlineReport()

    def encode(obs: Any) -> tuple[Any, NDArray[np.int64], NDArray[np.float64]]:
        bins = np.asarray(discretizer.digitize(np.asarray(obs, dtype=np.float64)), dtype=np.int64)
        idx, w = act.sparse(bins)
        return bins, idx, w

    for _ in range(episodes):
        obs, _info = env.reset(seed=int(rng.integers(2**31 - 1)))
        bins, idx, w = encode(obs)
        a = learner.act(bins, greedy=greedy, rng=rng)
        total = 0.0
        steps = 0
        for _t in range(max_steps):
            obs, reward, terminated, truncated, _info = env.step(a)
            r = float(reward)
            total += r
            steps += 1
            q = float(learner.weights[a][idx] @ w)
            q_next = None
            if r == 0.0 and not terminated:
                bins2, idx2, w2 = encode(obs)
                a2 = learner.act(bins2, greedy=greedy, rng=rng)
                q_next = float(learner.weights[a2][idx2] @ w2)
            delta = td_error(q, r, q_next, learner.gamma)
            learner.update(a, idx, w, delta)
            report.updates += 1
            if terminated or truncated or r != 0.0:
                break
            bins, idx, w, a = bins2, idx2, w2, a2
        report.steps.append(steps)
        report.returns.append(total)
        report.successes += int(total > 0)
    return report

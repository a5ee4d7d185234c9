"""Action selection, the one module: the test-time modes and the softmax of Eq. 3.

Modes (:data:`SELECTIONS`, this order everywhere — CLI, rollouts, grid world):

- ``greedy-random`` — the largest net activation, ties broken uniformly at
  random (an unlearnt state, all zero, acts at random: the paper's test);
- ``greedy`` — the largest net activation, ties to the lowest action index;
- ``softmax`` — Eq. 3 with the learner's β.

:func:`select_actions` (a learner's own greedy / softmax pick, batched),
:func:`select_action` (one action of a policy object in a mode, for
rollouts) and :func:`action_probs` (a mode's per-state probabilities over a
whole table, for the vectorized grid world) all implement these.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dockrl.errors import EvaluationError

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: The test-time action-selection modes.
SELECTIONS = ("greedy-random", "greedy", "softmax")


def softmax_probs(h: ArrayLike, beta: float) -> FloatArray:
    """Eq. 3 along the last axis, shifted by the max so large beta cannot overflow.

    >>> softmax_probs([0.0, 1.0], 500.0).round(6).tolist()
    [0.0, 1.0]
    >>> softmax_probs([[0.0, 0.0]], 500.0).tolist()
    [[0.5, 0.5]]
    """
    arr = np.asarray(h, dtype=np.float64)
    z = np.exp(beta * (arr - arr.max(axis=-1, keepdims=True)))
    out: FloatArray = z / z.sum(axis=-1, keepdims=True)
    return out


def select_actions(
    h: FloatArray, *, greedy: bool, beta: float, rng: np.random.Generator | None
) -> IntArray:
    """Actions for net activations ``h (..., A)``: argmax (lowest index on ties) or softmax.

    >>> select_actions(np.array([[1.0, 1.0, 0.0]]), greedy=True, beta=1.0, rng=None).tolist()
    [0]
    """
    if greedy:
        best: IntArray = np.argmax(h, axis=-1).astype(np.int64)
        return best
    gen = rng if rng is not None else np.random.default_rng()
    p = softmax_probs(h, beta)
    u = gen.random((*p.shape[:-1], 1))
    cdf = np.cumsum(p, axis=-1)
    picks: IntArray = (u >= cdf[..., :-1]).sum(axis=-1).astype(np.int64)
    return picks


def greedy_random(q: ArrayLike, rng: np.random.Generator) -> int:
    """The largest of ``q``; ties broken uniformly with ``rng`` (no draw without a tie).

    >>> greedy_random([0.0, 2.0, 1.0], np.random.default_rng(0))
    1
    """
    arr = q if type(q) is np.ndarray and q.ndim == 1 else np.asarray(q, dtype=np.float64)
    values = arr.reshape(-1).tolist()  # a few actions: plain floats
    top = max(values)
    best = [i for i, v in enumerate(values) if v == top]
    return best[0] if len(best) == 1 else best[int(rng.integers(len(best)))]


def select_action(
    policy: Any, state: NDArray[np.float64], selection: str, rng: np.random.Generator
) -> int:
    """One action of ``policy`` in ``state`` by mode ``selection`` (see the module doc).

    ``greedy-random`` uses ``policy.q_values`` (policies without it act
    greedily); ``greedy`` / ``softmax`` call ``policy.act(greedy=...)`` (the
    policy's own tie rule and β).
    """
    if selection == "greedy-random":
        q_values = getattr(policy, "q_values", None)
        if q_values is not None:
            return greedy_random(q_values(state), rng)
        return int(policy.act(state, greedy=True, rng=rng))
    return int(policy.act(state, greedy=selection == "greedy", rng=rng))


def check_selection(selection: str, where: str) -> None:
    """EvaluationError naming ``where`` unless ``selection`` is one of :data:`SELECTIONS`."""
    if selection not in SELECTIONS:
        msg = f"{where}: expected one of {list(SELECTIONS)}, got {selection!r}"
        raise EvaluationError(msg)


def action_probs(q: FloatArray, mode: str, beta: float) -> FloatArray:
    """Per-state action probabilities ``(A, S)`` of a mode for a table ``q[a, state]``.

    >>> q = np.array([[0.0, 1.0], [0.0, 0.0]])
    >>> action_probs(q, "greedy", 500.0).T.tolist()
    [[1.0, 0.0], [1.0, 0.0]]
    >>> action_probs(q, "greedy-random", 500.0).T.tolist()
    [[0.5, 0.5], [1.0, 0.0]]
    """
    check_selection(mode, "gridworld: mode")
    if mode == "greedy":
        p = np.zeros_like(q)
        p[np.argmax(q, axis=0), np.arange(q.shape[1])] = 1.0
        return p
    if mode == "greedy-random":
        top = (q == q.max(axis=0, keepdims=True)).astype(np.float64)
        out: FloatArray = top / top.sum(axis=0, keepdims=True)
        return out
    z = np.exp(beta * (q - q.max(axis=0, keepdims=True)))
    soft: FloatArray = z / z.sum(axis=0, keepdims=True)
    return soft

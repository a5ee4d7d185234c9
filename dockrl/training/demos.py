"""Demonstrations: the teacher's episodes in discretized form.

A :class:`Demonstration` holds, per frame *t*, the state bins ``s_t``, the
teacher's action ``a_t`` and ``next.reward[t]`` (the reward received after
``a_t``; 1.0 on the frame whose action reached the goal). The goal state
itself is not a frame (docs/architecture.md, frame semantics).

>>> d = Demonstration(np.array([[0], [1]]), np.array([1, 1]), np.array([0.0, 1.0]))
>>> len(d), d.reached_goal
(2, True)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dockrl.errors import TrainingError


@dataclass(frozen=True)
class Demonstration:
    """One teacher episode: ``bins (T, n)`` int64, ``actions (T,)`` int64, ``rewards (T,)``."""

    bins: NDArray[np.int64]
    actions: NDArray[np.int64]
    rewards: NDArray[np.float64]
    episode_index: int = -1

    def __post_init__(self) -> None:
        bins = np.asarray(self.bins)
        actions = np.asarray(self.actions).reshape(-1)
        rewards = np.asarray(self.rewards, dtype=np.float64).reshape(-1)
        where = f"episode {self.episode_index}"
        if bins.ndim != 2 or not np.issubdtype(bins.dtype, np.integer):
            msg = (
                f"{where}: observation.state_bins: expected int (T, n), "
                f"got {bins.dtype} {bins.shape}"
            )
            raise TrainingError(msg)
        if not np.issubdtype(actions.dtype, np.integer):
            msg = f"{where}: action_index: expected integers, got {actions.dtype}"
            raise TrainingError(msg)
        if not len(bins) == len(actions) == len(rewards) or len(bins) == 0:
            msg = (
                f"{where}: frames: need equal non-zero lengths, got bins {len(bins)}, "
                f"actions {len(actions)}, rewards {len(rewards)}"
            )
            raise TrainingError(msg)
        if not np.all(np.isfinite(rewards)):
            msg = f"{where}: next.reward: non-finite values"
            raise TrainingError(msg)
        object.__setattr__(self, "bins", bins.astype(np.int64, copy=False))
        object.__setattr__(self, "actions", actions.astype(np.int64, copy=False))
        object.__setattr__(self, "rewards", rewards)

    def __len__(self) -> int:
        return len(self.actions)

    @property
    def reached_goal(self) -> bool:
        """True when the last action was rewarded."""
        return bool(self.rewards[-1] > 0)


def check_demos(demos: Sequence[Demonstration], shape: tuple[int, ...], n_actions: int) -> None:
    """Raise :class:`TrainingError` unless every demo fits the grid and action set.

    >>> check_demos([Demonstration(np.array([[3]]), np.array([0]), np.array([1.0]))], (2,), 1)
    Traceback (most recent call last):
    ...
    dockrl.errors.TrainingError: episode -1: observation.state_bins: values outside the grid (2,)
    """
    if not demos:
        msg = "demonstrations: none given (need at least one episode)"
        raise TrainingError(msg)
    upper = np.asarray(shape)
    for d in demos:
        where = f"episode {d.episode_index}"
        if d.bins.shape[1] != len(shape):
            msg = (
                f"{where}: observation.state_bins: {d.bins.shape[1]} variables, "
                f"grid has {len(shape)}"
            )
            raise TrainingError(msg)
        if np.any(d.bins < 0) or np.any(d.bins >= upper):
            msg = f"{where}: observation.state_bins: values outside the grid {shape}"
            raise TrainingError(msg)
        if np.any(d.actions < 0) or np.any(d.actions >= n_actions):
            msg = f"{where}: action_index: values outside 0..{n_actions - 1}"
            raise TrainingError(msg)


def demos_from_columns(
    episode_index: ArrayLike,
    bins: ArrayLike,
    actions: ArrayLike,
    rewards: ArrayLike,
    *,
    source: str = "dataset",
) -> list[Demonstration]:
    """Group flat per-frame columns (dataset order) into demonstrations by episode.

    Frames keep their order inside an episode; episodes come out sorted by index.

    >>> ds = demos_from_columns([0, 0, 1], [[0], [1], [2]], [1, 1, 0], [0, 1, 1])
    >>> [len(d) for d in ds], ds[1].episode_index
    ([2, 1], 1)
    """
    ep = np.asarray(episode_index).reshape(-1)
    b = np.asarray(bins)
    if b.ndim == 1:
        b = b.reshape(-1, 1)
    a = np.asarray(actions)
    a = a.reshape(len(a), -1) if a.ndim else a.reshape(1, 1)
    r = np.asarray(rewards, dtype=np.float64).reshape(-1)
    if a.shape[1] != 1:
        msg = f"{source}: action_index: expected one value per frame, got shape {a.shape}"
        raise TrainingError(msg)
    if not len(ep) == len(b) == len(a) == len(r):
        msg = f"{source}: columns: lengths differ ({len(ep)}, {len(b)}, {len(a)}, {len(r)})"
        raise TrainingError(msg)
    order = np.argsort(ep, kind="stable")
    ep, b, a, r = ep[order], b[order], a[order, 0], r[order]
    cuts = np.flatnonzero(np.diff(ep)) + 1
    out = []
    for chunk in np.split(np.arange(len(ep)), cuts):
        if len(chunk):
            out.append(Demonstration(b[chunk], a[chunk], r[chunk], int(ep[chunk[0]])))
    return out

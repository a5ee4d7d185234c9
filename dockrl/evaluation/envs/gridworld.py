"""The paper's grid world (Section 3, Fig. 4): gymnasium env and vectorized evaluator.

A ``size x size`` grid of cells ``(x, y)``, one goal cell, actions UP (+y),
DOWN (-y), LEFT (-x), RIGHT (+x) and a binary reward (1 when a move reaches
the goal, which ends the episode). The paper does not say what a move into
a wall does; ``wall="stay"`` (default) leaves the agent where it is (the
step counts), ``wall="end"`` ends the episode as a failure. States are
numbered row-major over ``(x, y)``: ``index = x * size + y``, as the
``gridworld-25`` discretizer numbers them.

:func:`evaluate_q` steps many episodes at once in numpy on a table of net
activations ``q[actions, states]`` (greedily or by the softmax of Eq. 3);
:func:`greedy_analysis` finds the states from which the greedy policy never
reaches the goal (a move into a wall forever, or a cycle).

>>> world = GridWorld(size=5, goal=(2, 4))
>>> world.move(np.array([[0, 0], [2, 3]]), np.array([DOWN, UP]))[0].tolist()
[[0, 0], [2, 4]]
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from dockrl.errors import EvaluationError
from dockrl.training.hyperparameters import BETA
from dockrl.training.selection import action_probs

ACTION_NAMES = ("UP", "DOWN", "LEFT", "RIGHT")
UP, DOWN, LEFT, RIGHT = range(4)
#: (dx, dy) per action index
MOVES = np.array([[0, 1], [0, -1], [-1, 0], [1, 0]], dtype=np.int64)
WALL_MODES = ("stay", "end")

IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class GridWorld:
    """The static world: size, goal cell and what a move into a wall does."""

    size: int = 25
    goal: tuple[int, int] = (12, 24)
    wall: str = "stay"

    def __post_init__(self) -> None:
        if self.size < 2:
            msg = f"gridworld: size: need >= 2, got {self.size}"
            raise EvaluationError(msg)
        gx, gy = self.goal
        if not (0 <= gx < self.size and 0 <= gy < self.size):
            msg = f"gridworld: goal: {self.goal} outside the {self.size} x {self.size} grid"
            raise EvaluationError(msg)
        if self.wall not in WALL_MODES:
            msg = f"gridworld: wall: expected one of {list(WALL_MODES)}, got {self.wall!r}"
            raise EvaluationError(msg)

    @property
    def n_states(self) -> int:
        return self.size * self.size

    @property
    def goal_index(self) -> int:
        return self.goal[0] * self.size + self.goal[1]

    def index(self, cells: IntArray) -> IntArray:
        """Row-major state index of cells ``(..., 2)``.

        >>> GridWorld().index(np.array([1, 2])).item()
        27
        """
        out: IntArray = cells[..., 0] * self.size + cells[..., 1]
        return out

    def move(self, cells: IntArray, actions: IntArray) -> tuple[IntArray, BoolArray]:
        """Next cells and whether each move ran into a wall (then the cell is kept)."""
        target = cells + MOVES[actions]
        hit = np.any((target < 0) | (target >= self.size), axis=-1)
        out: IntArray = np.where(hit[..., None], cells, target)
        return out, hit

    def random_starts(self, n: int, rng: np.random.Generator) -> IntArray:
        """``n`` start cells drawn uniformly from the non-goal cells."""
        idx = rng.integers(0, self.n_states - 1, size=n)
        idx = idx + (idx >= self.goal_index)
        return np.stack([idx // self.size, idx % self.size], axis=-1).astype(np.int64)

    def check_cell(self, cell: Any, where: str) -> IntArray:
        arr = np.asarray(cell, dtype=np.float64).reshape(-1)
        if arr.shape != (2,) or not np.all(np.isfinite(arr)):
            msg = f"gridworld: {where}: expected two finite numbers [x, y], got {cell!r}"
            raise EvaluationError(msg)
        c = np.rint(arr).astype(np.int64)
        if np.any(c < 0) or np.any(c >= self.size):
            msg = f"gridworld: {where}: {c.tolist()} outside the {self.size} x {self.size} grid"
            raise EvaluationError(msg)
        return c


class GridWorldEnv(gym.Env[NDArray[np.float32], np.int64]):
    """Gymnasium env of the grid world; observation float32 ``[x, y]``.

    ``reset(options={"start_pose": [x, y]})`` starts from a given cell,
    otherwise from a uniformly random non-goal cell. ``info["outcome"]`` is
    ``success`` when the goal is reached, ``aborted`` at the step cap or when
    a move into a wall ends the episode (``wall="end"``).
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012
    action_names = ACTION_NAMES

    def __init__(
        self,
        size: int = 25,
        goal: tuple[int, int] = (12, 24),
        wall: str = "stay",
        max_steps: int | None = 10_000,
        render_mode: str | None = None,
    ) -> None:
        self.world = GridWorld(size, (int(goal[0]), int(goal[1])), wall)
        self.max_steps = max_steps
        self.render_mode = render_mode
        self.observation_space = gym.spaces.Box(0.0, float(size - 1), (2,), np.float32)
        self.action_space = gym.spaces.Discrete(4)
        self._cell = np.zeros(2, dtype=np.int64)
        self._steps = 0

    def _obs(self) -> NDArray[np.float32]:
        return self._cell.astype(np.float32)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        start = (options or {}).get("start_pose", (options or {}).get("start"))
        if start is not None:
            self._cell = self.world.check_cell(start, "options.start_pose")
        else:
            self._cell = self.world.random_starts(1, self.np_random)[0]
        self._steps = 0
        return self._obs(), {"true_pose": self._cell.astype(np.float64).tolist()}

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        a = int(action)
        if not 0 <= a < 4:
            msg = f"gridworld: action: {action!r} not in 0..3 {list(ACTION_NAMES)}"
            raise EvaluationError(msg)
        cell, hit = self.world.move(self._cell, np.array(a, dtype=np.int64))
        self._cell = cell
        self._steps += 1
        info: dict[str, Any] = {
            "true_pose": cell.astype(np.float64).tolist(),
            "hit_wall": bool(hit),
        }
        if tuple(cell.tolist()) == self.world.goal:
            info["outcome"] = "success"
            return self._obs(), 1.0, True, False, info
        if bool(hit) and self.world.wall == "end":
            info["outcome"] = "aborted"
            return self._obs(), 0.0, True, False, info
        truncated = self.max_steps is not None and self._steps >= self.max_steps
        if truncated:
            info["outcome"] = "aborted"
        return self._obs(), 0.0, False, truncated, info


# --- vectorized evaluation -----------------------------------------------------------
@dataclass
class GridEvaluation:
    """Per-episode results of :func:`evaluate_q`."""

    steps: IntArray
    reached: BoolArray
    capped: BoolArray
    starts: IntArray
    agent_steps: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def n_capped(self) -> int:
        return int(self.capped.sum())


def _check_q(q: NDArray[np.float64], world: GridWorld) -> None:
    if q.ndim != 2 or q.shape != (4, world.n_states):
        msg = f"gridworld: q: expected shape (4, {world.n_states}), got {q.shape}"
        raise EvaluationError(msg)


def action_cdf(q: NDArray[np.float64], mode: str, beta: float) -> NDArray[np.float64]:
    """``(S, A - 1)`` cumulative probabilities; action = number of entries <= u."""
    cdf: NDArray[np.float64] = np.cumsum(action_probs(q, mode, beta), axis=0)[:-1].T.copy()
    return cdf


def transition_table(world: GridWorld) -> tuple[IntArray, BoolArray, BoolArray]:
    """``next[state, action]``, ``terminal[state]`` and ``success[state]``.

    One extra state (index ``n_states``) stands for "ended at a wall"
    (``wall="end"``).

    >>> nxt, terminal, success = transition_table(GridWorld(size=2, goal=(1, 1)))
    >>> nxt[0].tolist(), terminal.tolist()
    ([1, 0, 0, 2], [False, False, False, True, True])
    """
    n = world.n_states
    cells = np.stack([np.arange(n) // world.size, np.arange(n) % world.size], axis=-1)
    nxt = np.empty((n, 4), dtype=np.int64)
    for a in range(4):
        moved, hit = world.move(cells, np.full(n, a, dtype=np.int64))
        nxt[:, a] = world.index(moved)
        if world.wall == "end":
            nxt[hit, a] = n
    terminal = np.zeros(n + 1, dtype=bool)
    terminal[[world.goal_index, n]] = True
    success = np.zeros(n + 1, dtype=bool)
    success[world.goal_index] = True
    return nxt, terminal, success


def evaluate_q(
    q: NDArray[np.float64],
    world: GridWorld,
    starts: IntArray,
    *,
    mode: str = "softmax",
    beta: float = BETA,
    max_steps: int = 10_000,
    rng: np.random.Generator | None = None,
) -> GridEvaluation:
    """Run one episode per start cell at once; ``q[a, state]`` are the net activations.

    ``mode="greedy"`` takes the largest ``q`` (lowest index on ties),
    ``"greedy-random"`` breaks ties uniformly at random, ``"softmax"``
    samples Eq. 3 with ``beta``. Episodes end at the goal,
    at a wall (``wall="end"``) or after ``max_steps`` steps (``capped``).
    """
    gen = rng if rng is not None else np.random.default_rng(0)
    return evaluate_q_groups(q, world, [starts], [gen], mode=mode, beta=beta, max_steps=max_steps)[
        0
    ]


def evaluate_q_groups(
    q: NDArray[np.float64],
    world: GridWorld,
    starts: Sequence[IntArray],
    rngs: Sequence[np.random.Generator],
    *,
    mode: str = "softmax",
    beta: float = BETA,
    max_steps: int = 10_000,
    block: int = 256,
) -> list[GridEvaluation]:
    """:func:`evaluate_q` for several groups (e.g. seeds) stepped together.

    Group *k* draws its random numbers from ``rngs[k]`` only (in blocks of
    ``block`` steps for its live episodes), so its results do not depend on
    the other groups.
    """
    _check_q(q, world)
    if max_steps < 1:
        msg = f"gridworld: max_steps: need >= 1, got {max_steps}"
        raise EvaluationError(msg)
    if len(starts) != len(rngs):
        msg = f"gridworld: rngs: {len(rngs)} generators for {len(starts)} groups"
        raise EvaluationError(msg)
    groups = [np.asarray(st, dtype=np.int64).reshape(-1, 2) for st in starts]
    for st in groups:
        if st.size and (st.min() < 0 or st.max() >= world.size):
            msg = f"gridworld: starts: cells outside the {world.size} x {world.size} grid"
            raise EvaluationError(msg)
    sizes = [len(st) for st in groups]
    all_starts = np.concatenate(groups) if groups else np.zeros((0, 2), dtype=np.int64)
    group_of = np.repeat(np.arange(len(groups)), sizes)
    n = len(all_starts)
    nxt, terminal, success = transition_table(world)
    s = world.index(all_starts)
    steps = np.zeros(n, dtype=np.int64)
    reached = s == world.goal_index
    ids = np.flatnonzero(~reached)
    s = s[ids]
    greedy = mode == "greedy"
    if greedy:
        det = np.append(nxt[np.arange(world.n_states), np.argmax(q, axis=0)], world.n_states)
    else:
        cdf = action_cdf(q, mode, beta)
        buf = np.empty((n, block))
    for t in range(1, max_steps + 1):
        if ids.size == 0:
            break
        if greedy:
            s = det[s]
        else:
            col = (t - 1) % block
            if col == 0:
                g = group_of[ids]
                for k in np.unique(g):
                    rows = ids[g == k]
                    buf[rows] = rngs[k].random((rows.size, block))
            u = buf[ids, col]
            s = nxt[s, (u[:, None] >= cdf[s]).sum(axis=1)]
        done = terminal[s]
        if done.any():
            steps[ids[done]] = t
            reached[ids[done & success[s]]] = True
            keep = ~done
            ids, s = ids[keep], s[keep]
    capped = np.zeros(n, dtype=bool)
    capped[ids] = True
    steps[ids] = max_steps
    out = []
    bounds = np.cumsum([0, *sizes])
    for k in range(len(groups)):
        sl = slice(bounds[k], bounds[k + 1])
        out.append(
            GridEvaluation(steps[sl], reached[sl], capped[sl], groups[k], int(steps[sl].sum()))
        )
    return out


@dataclass
class GreedyAnalysis:
    """Where the greedy policy leads from every state."""

    steps_to_goal: IntArray  # -1 where the goal is never reached
    trap_states: int  # non-goal states that never reach the goal
    wall_pushers: int  # states whose greedy action runs into a wall (a self-loop)
    cycle_states: int  # states on a greedy cycle of length >= 2


def greedy_analysis(q: NDArray[np.float64], world: GridWorld) -> GreedyAnalysis:
    """Follow the deterministic greedy policy from every state (``wall="stay"`` dynamics).

    >>> w = GridWorld(size=3, goal=(2, 2))
    >>> q = np.zeros((4, 9)); q[UP] = 1.0  # always UP: only x = 2 reaches the goal
    >>> g = greedy_analysis(q, w)
    >>> g.trap_states, g.wall_pushers
    (6, 2)
    """
    _check_q(q, world)
    n = world.n_states
    cells = np.stack([np.arange(n) // world.size, np.arange(n) % world.size], axis=-1)
    greedy_a = np.argmax(q, axis=0).astype(np.int64)
    nxt_cells, hit = world.move(cells, greedy_a)
    nxt = world.index(nxt_cells)
    goal = world.goal_index
    nxt[goal] = goal
    steps = np.full(n, -1, dtype=np.int64)
    steps[goal] = 0
    # reverse relaxation: at most n rounds along the functional graph
    for _ in range(n):
        known = steps[nxt] >= 0
        new = (steps < 0) & known & ~(hit & (world.wall == "end"))
        if not new.any():
            break
        steps[new] = steps[nxt[new]] + 1
    wall_push = hit & (np.arange(n) != goal)
    # states on a cycle of length >= 2: iterate the map n times from every state
    cur = np.arange(n)
    for _ in range(n):
        cur = nxt[cur]
    on_cycle = np.zeros(n, dtype=bool)
    probe = cur.copy()
    for _ in range(n):
        on_cycle[probe] = True
        probe = nxt[probe]
        if np.array_equal(probe, cur):
            break
    on_cycle[goal] = False
    cycle_states = int((on_cycle & (nxt != np.arange(n))).sum())
    traps = int(((steps < 0) & (np.arange(n) != goal)).sum())
    return GreedyAnalysis(steps, traps, int((wall_push & (steps < 0)).sum()), cycle_states)

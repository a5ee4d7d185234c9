"""Benchmark the learner, the Table 1 run and the vectorized grid world.

In one run:

* ``updates_per_s``: supervised SARSA updates per second (Gaussian, the
  Table 1 demonstrations, 300 trials);
* ``table1``: wall time of the whole ``reproduce_table1`` (dataset written and
  read back, both activations, all seeds, three test modes, random policy)
  against a straightforward dense implementation written here (full Gaussian
  over all 625 states per step, full ``W @ s`` per step, one python loop per
  test episode) doing the same work; target ratio >= 10;
* ``update_us``: cost of one update (activation + Eq. 6 + Eq. 7) at 10^3,
  10^4, 10^5 and 10^6 states (3-D grids, 6 actions, sigma 0.85); target
  10^6 / 10^3 within 2x;
* ``agent_steps_per_s``: vectorized grid-world agent-steps/s (10^4 random
  agents); target >= 10^6.

The last line is one JSON object with all figures.

    .venv/bin/python bench/train.py [--seeds 10]
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from dockrl.evaluation.envs.gridworld import MOVES, GridWorld, evaluate_q
from dockrl.experiments.table1 import Table1Config, paper_routes, reproduce_table1, route_actions
from dockrl.training.activation import GaussianActivation
from dockrl.training.demos import Demonstration
from dockrl.training.sarsa import SupervisedSarsa
from dockrl.training.selection import SELECTIONS

SIZE, GOAL = 25, (12, 24)


def table1_demos() -> list[Demonstration]:
    out = []
    for route in paper_routes(SIZE, GOAL):
        cells, acts = route_actions(route)
        rewards = np.zeros(len(acts))
        rewards[-1] = 1.0
        out.append(Demonstration(cells, acts, rewards))
    return out


# --- the straightforward dense baseline -------------------------------------------
GRID = np.stack(np.meshgrid(np.arange(SIZE), np.arange(SIZE), indexing="ij"), -1).reshape(-1, 2)


def dense_s(kind: str, cell: np.ndarray, sigma: float = 0.85) -> np.ndarray:
    """Full activation vector over all states, recomputed every step."""
    if kind == "single":
        s = np.zeros(SIZE * SIZE)
        s[cell[0] * SIZE + cell[1]] = 1.0
        return s
    d2 = ((GRID - cell) ** 2).sum(axis=1)
    g = np.exp(-d2 / (2 * sigma**2))
    return g / g.sum()


def dense_train(kind: str, demos: list[Demonstration], trials: int) -> np.ndarray:
    W = np.zeros((4, SIZE * SIZE))
    for t in range(trials):
        d = demos[t % len(demos)]
        for k in range(len(d)):
            s = dense_s(kind, d.bins[k])
            a = int(d.actions[k])
            q = W[a] @ s
            if d.rewards[k] != 0:
                delta = d.rewards[k] - q
            else:
                s2 = dense_s(kind, d.bins[k + 1])
                delta = 0.65 * (W[int(d.actions[k + 1])] @ s2) - q
            W[a] += 0.5 * delta * s
    return W


def dense_episode(
    W: np.ndarray, kind: str, start: np.ndarray, mode: str, rng: Any, cap: int
) -> int:
    cell = start.copy()
    for step in range(1, cap + 1):
        h = W @ dense_s(kind, cell)
        if mode == "greedy":
            a = int(np.argmax(h))
        elif mode == "greedy-random":
            top = np.flatnonzero(h == h.max())
            a = int(top[int(rng.random() * len(top))])
        else:
            p = np.exp(500.0 * (h - h.max()))
            a = int(np.searchsorted(np.cumsum(p / p.sum()), rng.random() * 1.0, side="right"))
            a = min(a, 3)
        nxt = cell + MOVES[a]
        if np.all((nxt >= 0) & (nxt < SIZE)):
            cell = nxt
        if cell[0] == GOAL[0] and cell[1] == GOAL[1]:
            return step
    return cap


def dense_table1(seeds: int, n_test: int, cap: int) -> float:
    t0 = time.perf_counter()
    world = GridWorld(SIZE, GOAL)
    demos = table1_demos()
    seqs = np.random.SeedSequence(20120101).spawn(seeds)
    starts = [world.random_starts(n_test, np.random.default_rng(s)) for s in seqs]
    for kind in ("single", "gaussian"):
        W = dense_train(kind, demos, 300)
        for k in range(seeds):
            rng = np.random.default_rng(k)
            for mode in SELECTIONS:
                for st in starts[k]:
                    dense_episode(W, kind, st, mode, rng, cap)
    zeros = np.zeros((4, SIZE * SIZE))
    for k in range(seeds):
        rng = np.random.default_rng(100 + k)
        for st in starts[k]:
            dense_episode(zeros, "single", st, "softmax", rng, cap)
    return time.perf_counter() - t0


# --- figures -------------------------------------------------------------------------
def updates_per_s() -> float:
    demos = table1_demos()
    m = SupervisedSarsa(625, 4, GaussianActivation((SIZE, SIZE), 0.85))
    t0 = time.perf_counter()
    rep = m.fit(demos, trials=300)
    return rep.updates / (time.perf_counter() - t0)


def update_cost_us(shape: tuple[int, int, int], frames: int = 2000, trials: int = 10) -> float:
    """Mean seconds per update of ``fit`` (activation encoding amortized over the trials)."""
    rng = np.random.default_rng(0)
    lo = np.array([min(3, s // 2) for s in shape])
    hi = np.array(shape) - lo
    bins = rng.integers(lo, hi, size=(frames, 3))
    acts = rng.integers(0, 6, size=frames)
    rewards = np.zeros(frames)
    rewards[-1] = 1.0
    demo = Demonstration(bins, acts, rewards)
    m = SupervisedSarsa(int(np.prod(shape)), 6, GaussianActivation(shape, 0.85))
    m.fit([demo], trials=1)  # warm up (pages of W)
    t0 = time.perf_counter()
    m.fit([demo], trials=trials)
    return (time.perf_counter() - t0) / (trials * frames) * 1e6


def agent_steps_per_s() -> float:
    world = GridWorld(SIZE, GOAL)
    rng = np.random.default_rng(0)
    starts = world.random_starts(10_000, rng)
    t0 = time.perf_counter()
    res = evaluate_q(np.zeros((4, 625)), world, starts, mode="softmax", max_steps=50_000, rng=rng)
    return res.agent_steps / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--n-test", type=int, default=100)
    args = parser.parse_args()
    out: dict[str, Any] = {}
    out["updates_per_s"] = updates_per_s()
    print(f"learner: {out['updates_per_s']:,.0f} updates/s (Gaussian, 25x25, 300 trials)")

    t0 = time.perf_counter()
    reproduce_table1(Table1Config(seeds=args.seeds, n_test=args.n_test))
    ours = time.perf_counter() - t0
    dense = dense_table1(args.seeds, args.n_test, 50_000)
    out["table1"] = {"seeds": args.seeds, "dockrl_s": ours, "dense_s": dense, "ratio": dense / ours}
    print(
        f"table1 ({args.seeds} seeds): dockrl {ours:.2f} s, dense loop {dense:.2f} s, "
        f"ratio {dense / ours:.1f}x (target >= 10)"
    )

    shapes = {"1e3": (10, 10, 10), "1e4": (22, 22, 21), "1e5": (47, 46, 46), "1e6": (100, 100, 100)}
    out["update_us"] = {k: update_cost_us(s) for k, s in shapes.items()}
    ratio = out["update_us"]["1e6"] / out["update_us"]["1e3"]
    out["update_ratio_1e6_1e3"] = ratio
    print(
        "update cost: "
        + ", ".join(f"{k} states {v:.1f} us" for k, v in out["update_us"].items())
        + f"; 1e6/1e3 = {ratio:.2f} (target <= 2)"
    )

    out["agent_steps_per_s"] = agent_steps_per_s()
    print(f"vectorized grid world: {out['agent_steps_per_s']:,.0f} agent-steps/s (target >= 1e6)")
    print(json.dumps(out))


if __name__ == "__main__":
    main()

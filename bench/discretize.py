"""Benchmark the Discretizer and the discretize stage against their baselines.

* ``transform``: ``Discretizer.transform`` on N states of the ``dock-backward``
  preset (NaN -> absent included), vs the baseline of a per-state Python loop
  in the style of Gymnasium's ``DiscretizeObservation.observation``
  (``np.digitize`` per dimension, then ``np.ravel_multi_index``); both are
  checked to agree.
* ``stage``: ``discretize_dataset`` on a numeric-only dataset (no camera) vs
  the floor of reading the episodes (``DatasetReader.iter_episodes``) plus
  writing them unchanged (``write_dataset``): the stage's own overhead.

Prints ratios and ends with one JSON line.

    .venv/bin/python bench/discretize.py [--states 200000] [--episodes 40] [--length 50]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.writer import write_dataset
from dockrl.datasets.spec.discretizer import Discretizer, load_preset
from dockrl.pipeline.stages.discretize import discretize_dataset


def loop_baseline(disc: Discretizer, states: np.ndarray) -> np.ndarray:
    """Per-state loop, one ``np.digitize`` per dimension (Gymnasium style)."""
    inner = [e[1:-1] for e in disc.edges]
    lo = np.array([v.lo for v in disc.variables])
    hi = np.array([v.hi for v in disc.variables])
    absent = disc.absent_bin
    out = np.empty(len(states), dtype=np.int64)
    for i, s in enumerate(states):
        idx = []
        for j, x in enumerate(s):
            if np.isnan(x):
                idx.append(absent[j])
            else:
                c = min(max(x, lo[j]), hi[j])
                idx.append(min(int(np.digitize(c, inner[j])), len(inner[j])))
        out[i] = np.ravel_multi_index(tuple(idx), disc.shape)
    return out


def timed(fn: Any, *args: Any, repeat: int = 3) -> tuple[float, Any]:
    best, result = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn(*args)
        best = min(best, time.perf_counter() - t0)
    return best, result


def states_for(disc: Discretizer, n: int, rng: np.random.Generator) -> np.ndarray:
    lo = np.array([v.lo for v in disc.variables])
    hi = np.array([v.hi for v in disc.variables])
    states = rng.uniform(lo - 2.0, hi + 2.0, size=(n, len(lo)))
    states[rng.random((n, len(lo))) < 0.1 * np.array([b is not None for b in disc.absent_bin])] = (
        np.nan
    )
    return states


def bench_stage(tmp: Path, episodes: int, length: int) -> dict[str, float]:
    feats = {
        "observation.state": Feature("float32", (3,), ["d", "phi", "alpha"]),
        "action": Feature("int64", (1,), ["action_index"]),
        "next.reward": Feature("float32", (1,)),
    }
    rng = np.random.default_rng(1)
    eps = []
    for _ in range(episodes):
        st = rng.uniform([15, -7, -0.35], [45, 7, 0.35], size=(length, 3)).astype(np.float32)
        cols = {
            "observation.state": st,
            "action": rng.integers(0, 6, (length, 1)),
            "next.reward": np.zeros((length, 1), np.float32),
        }
        eps.append((cols, "dock forward"))
    src = write_dataset(tmp / "src", eps, fps=10, features=feats)

    def floor(k: int) -> None:
        reader = DatasetReader(src)
        out = [({f: e.frames[f] for f in feats}, e.task) for e in reader.iter_episodes()]
        write_dataset(tmp / f"floor-{k}", out, fps=10, features=feats)

    def stage(k: int) -> None:
        discretize_dataset(src, tmp / f"stage-{k}", "dock-forward", coverage=False)

    t_floor = min(_once(floor, k) for k in range(2))
    t_stage = min(_once(stage, k) for k in range(2))
    return {"floor_s": t_floor, "stage_s": t_stage, "stage_over_floor": t_stage / t_floor}


def _once(fn: Any, k: int) -> float:
    t0 = time.perf_counter()
    fn(k)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--states", type=int, default=200_000)
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--length", type=int, default=50)
    args = ap.parse_args()
    disc = load_preset("dock-backward").discretizer
    states = states_for(disc, args.states, np.random.default_rng(0))
    n_loop = min(args.states, 20_000)
    t_vec, (_, index) = timed(disc.transform, states)
    t_loop, loop_index = timed(loop_baseline, disc, states[:n_loop], repeat=1)
    if not np.array_equal(loop_index, index[:n_loop]):
        raise SystemExit("transform and the loop baseline disagree")
    vec_rate = args.states / t_vec
    loop_rate = n_loop / t_loop
    print(f"transform: {vec_rate:,.0f} states/s; loop baseline {loop_rate:,.0f} states/s")
    print(f"  speed-up transform / loop: {vec_rate / loop_rate:.1f}x")
    with tempfile.TemporaryDirectory() as tmp:
        stage = bench_stage(Path(tmp), args.episodes, args.length)
    frames = args.episodes * args.length
    print(
        f"stage: discretize {frames} frames in {stage['stage_s']:.2f} s;"
        f" read+write floor {stage['floor_s']:.2f} s; ratio {stage['stage_over_floor']:.2f}"
    )
    result = {
        "bench": "discretize",
        "states": args.states,
        "transform_states_per_s": round(vec_rate),
        "loop_states_per_s": round(loop_rate),
        "transform_speedup": round(vec_rate / loop_rate, 1),
        "stage_frames": frames,
        "stage_s": round(stage["stage_s"], 3),
        "floor_s": round(stage["floor_s"], 3),
        "stage_over_floor": round(stage["stage_over_floor"], 2),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()

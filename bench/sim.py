"""Benchmark the simulated tele-operation and evaluation paths (not a test).

Measures in one run (same machine load):

* ``teleop_analytic`` / ``teleop_rendered``: env steps/s of tele-operated
  episodes (expert operator, ``teleoperate``) with analytic perception and
  with rendered perception (pybullet camera + ArUco detection);
* ``evaluate_w1`` / ``evaluate_w2``: episodes/s of ``evaluate_policy`` on
  ``dock-forward`` (analytic) with 1 and 2 worker processes (process start-up
  included), for a fixed random-weight policy; the two results must be
  identical (checked).

Ratios are against ``teleop_analytic`` (steps/s) and ``evaluate_w1``
(episodes/s) measured in the same run. Last line: one JSON object.

    .venv/bin/python bench/sim.py [--episodes 40] [--rendered-episodes 4] [--eval-episodes 1000]
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np


def _teleop_rate(perception: str, n: int) -> tuple[float, int]:
    from dockrl.evaluation.envs.docking.envs import DockForwardEnv
    from dockrl.evaluation.envs.docking.teleop import ExpertOperator, teleoperate

    env = DockForwardEnv(perception=perception)
    op = ExpertOperator(env.scenario, hfov=env.camera.hfov)
    teleoperate(env, op, seed=10_000)  # warm-up (pybullet / OpenCV initialisation)
    steps = 0
    t0 = time.perf_counter()
    for s in range(n):
        steps += teleoperate(env, op, seed=s).steps
    dt = time.perf_counter() - t0
    env.close()
    return steps / dt, steps


def _random_policy() -> Any:
    from dockrl.datasets.spec.discretizer import load_preset
    from dockrl.training.activation import GaussianActivation
    from dockrl.training.policy import Policy
    from dockrl.training.sarsa import SupervisedSarsa

    bundle = load_preset("dock-forward")
    shape = bundle.discretizer.shape
    n = int(np.prod(shape))
    names = list(bundle.actions.names)
    weights = np.random.default_rng(0).uniform(0, 1e-3, (len(names), n))
    weights[0] += 1e-3  # lean forward, so episodes are docking-like in length
    model = SupervisedSarsa(n, len(names), GaussianActivation(shape), weights=weights)
    return Policy(model, bundle.spec.to_dict(), names)


def _evaluate_rate(policy: Any, n: int, workers: int) -> tuple[float, Any]:
    from dockrl.evaluation.rollouts import evaluate_policy

    t0 = time.perf_counter()
    res = evaluate_policy(policy, "dock-forward", n, seed=0, workers=workers)
    return n / (time.perf_counter() - t0), res


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--episodes", type=int, default=40, help="analytic tele-op episodes")
    ap.add_argument("--rendered-episodes", type=int, default=4)
    ap.add_argument("--eval-episodes", type=int, default=1000)
    args = ap.parse_args()

    analytic, n_a = _teleop_rate("analytic", args.episodes)
    rendered, n_r = _teleop_rate("rendered", args.rendered_episodes)
    print(f"teleop analytic : {analytic:9.1f} steps/s ({n_a} steps)   ratio 1.00 (baseline)")
    print(
        f"teleop rendered : {rendered:9.1f} steps/s ({n_r} steps)   "
        f"ratio {rendered / analytic:.4f} (analytic is {analytic / rendered:.0f}x faster)"
    )
    policy = _random_policy()
    w1, r1 = _evaluate_rate(policy, args.eval_episodes, 1)
    w2, r2 = _evaluate_rate(policy, args.eval_episodes, 2)
    same = [(e.outcome, e.steps) for e in r1.episodes] == [
        (e.outcome, e.steps) for e in r2.episodes
    ]
    mean_steps = float(np.mean([e.steps for e in r1.episodes]))
    print(f"evaluate 1 worker : {w1:8.1f} episodes/s ({mean_steps:.1f} steps/episode)   ratio 1.00")
    print(f"evaluate 2 workers: {w2:8.1f} episodes/s   ratio {w2 / w1:.2f}   identical: {same}")
    print(
        json.dumps(
            {
                "teleop_analytic_steps_per_s": round(analytic, 1),
                "teleop_rendered_steps_per_s": round(rendered, 2),
                "rendered_over_analytic": round(rendered / analytic, 5),
                "evaluate_w1_episodes_per_s": round(w1, 2),
                "evaluate_w2_episodes_per_s": round(w2, 2),
                "w2_over_w1": round(w2 / w1, 3),
                "eval_episodes": args.eval_episodes,
                "mean_steps_per_episode": round(mean_steps, 2),
                "workers_identical": same,
            }
        )
    )


if __name__ == "__main__":
    main()

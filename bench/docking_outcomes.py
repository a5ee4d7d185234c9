"""Outcome rates of the docking envs under the simulated expert (true-pose operator).

Runs the evaluation engineer's :class:`ExpertOperator` (no operator noise)
in ``DockForwardEnv`` / ``DockBackwardEnv`` with their default perceived-goal
tests, analytic perception by default, and reports success / false positive
/ aborted rates and steps. The baseline is the same run with a noise-free
robot and perception (ratios: noisy / noise-free success rate). Last line:
one JSON object.

    .venv/bin/python bench/docking_outcomes.py [--episodes 200] [--perception analytic]
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from typing import Any

import numpy as np

from dockrl.evaluation.envs.docking.envs import DockBackwardEnv, DockEnv, DockForwardEnv
from dockrl.evaluation.envs.docking.teleop import ExpertOperator, OperatorNoise


def run(env: DockEnv, episodes: int, seed: int) -> dict[str, Any]:
    op = ExpertOperator(env.scenario, noise=OperatorNoise(0.0))
    rng = np.random.default_rng(seed)
    outcomes: Counter[str] = Counter()
    steps = []
    for ep in range(episodes):
        _, info = env.reset(seed=seed + ep)
        while True:
            action, _ = op.act(info["true_pose"], rng)
            _, _, term, trunc, info = env.step(action)
            if term or trunc:
                break
        key = info["outcome"] + (f":{info['abort_reason']}" if info["abort_reason"] else "")
        outcomes[key] += 1
        if info["outcome"] == "success":
            steps.append(info["step"])
    return {
        "success": outcomes["success"] / episodes,
        "false_positive": outcomes["false_positive"] / episodes,
        "outcomes": dict(outcomes),
        "steps_mean": float(np.mean(steps)) if steps else None,
        "steps_std": float(np.std(steps)) if steps else None,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--perception", default="analytic")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    out: dict[str, Any] = {"episodes": args.episodes, "perception": args.perception}
    for name, cls in (("forward", DockForwardEnv), ("backward", DockBackwardEnv)):
        t0 = time.perf_counter()
        noisy = run(cls(perception=args.perception), args.episodes, args.seed)
        exact = run(
            cls(perception=args.perception, noise=False, perception_noise=False),
            args.episodes,
            args.seed,
        )
        ratio = noisy["success"] / exact["success"] if exact["success"] else float("nan")
        print(
            f"{name:8s} noisy: success {noisy['success']:.2f} false+ {noisy['false_positive']:.2f}"
            f" steps {noisy['steps_mean']:.1f}±{noisy['steps_std']:.1f} {noisy['outcomes']}"
        )
        print(
            f"{'':8s} exact: success {exact['success']:.2f} false+ {exact['false_positive']:.2f}"
            f" {exact['outcomes']}   ratio {ratio:.2f}   ({time.perf_counter() - t0:.1f} s)"
        )
        out[name] = {"noisy": noisy, "noise_free": exact, "success_ratio": ratio}
    print(json.dumps(out))


if __name__ == "__main__":
    main()

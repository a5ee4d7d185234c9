"""What does dockrl add to a task's own cost? Evaluating MountainCar-v0 vs a bare env loop.

A Gaussian-activation policy is trained on demonstrations of
``examples/mountaincar/operator.py`` (the example's spec). Then, alternated in
one run, best of ``--repeats``:

- **dockrl**: ``dockrl.pipeline.stages.evaluate.evaluate(policy, task.toml,
  EvaluateOptions(episodes=N))`` -- what ``dockrl evaluate POLICY --task task.toml
  --episodes N`` runs (task file parsed, env built from it, observation -> state,
  discretize, action values, greedy choice, outcome, summary), one worker, in-process;
- **bare**: ``gymnasium.make("MountainCar-v0")`` and ``env.step`` over the
  *same* actions from the same reset seeds (taken from one recorded dockrl
  evaluation), nothing else.

Prints both times, the overhead ratio ``(dockrl - bare) / bare`` (the goal:
at most 1.5) and ``dockrl / bare``; the last line is one JSON object.

    .venv/bin/python bench/task_eval.py [--episodes 100] [--repeats 5] [--demos 10]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "mountaincar"
GOAL = 1.5


def _demonstrations(n: int, disc: Any) -> list[Any]:
    """``n`` operator episodes as training demonstrations (bins, action indices, rewards)."""
    import gymnasium as gym

    from dockrl.evaluation.tasks.gym_task import load_object
    from dockrl.training.demos import Demonstration

    act = load_object("operator.py:act", str(EXAMPLE), "operator", "function")
    names = ["LEFT", "NONE", "RIGHT"]
    env = gym.make("MountainCar-v0")
    demos = []
    for seed in range(n):
        obs, info = env.reset(seed=1000 + seed)
        states, actions, rewards = [], [], []
        while True:
            a = names.index(act(obs, info))
            states.append(np.asarray(obs, dtype=np.float64))
            actions.append(a)
            obs, _r, terminated, truncated, info = env.step(a)
            rewards.append(1.0 if terminated else 0.0)
            if terminated or truncated:
                break
        demos.append(Demonstration(disc.digitize(np.array(states)), np.array(actions),
                                   np.array(rewards)))  # fmt: skip
    env.close()
    return demos


def train(out: Path, n_demos: int) -> Path:
    """A Gaussian-activation SARSA policy on the operator's demonstrations."""
    from dockrl.datasets.spec.discretizer import load_spec
    from dockrl.training.activation import GaussianActivation
    from dockrl.training.policy import Policy
    from dockrl.training.sarsa import SupervisedSarsa

    bundle = load_spec(EXAMPLE / "spec.toml")
    disc = bundle.discretizer
    act = GaussianActivation(disc.shape, 0.85, radius=3.0)
    model = SupervisedSarsa(act.n_states, 3, act)
    model.fit(_demonstrations(n_demos, disc), trials=30)
    return Policy(model, disc.to_dict(), ["LEFT", "NONE", "RIGHT"]).save(out)


def dockrl_eval(policy: Path, episodes: int) -> dict[str, Any]:
    from dockrl.pipeline.stages.evaluate import EvaluateOptions, evaluate

    return evaluate(
        policy, str(EXAMPLE / "task.toml"), EvaluateOptions(episodes=episodes, seed=0, workers=1)
    ).summary


def recorded_actions(policy: Path, episodes: int) -> list[tuple[int, list[int]]]:
    """(reset seed, action indices) of every episode of the same evaluation."""
    from dockrl.evaluation.rollouts import evaluate_policy
    from dockrl.evaluation.tasks.registry import resolve_task
    from dockrl.training.policy import Policy

    task = resolve_task(str(EXAMPLE / "task.toml"))
    res = evaluate_policy(Policy.load(policy), task.entry_point, episodes, seed=0, workers=1,
                          record_trajectories=True)  # fmt: skip
    names = ["LEFT", "NONE", "RIGHT"]
    return [(e.seed, [names.index(a) for a in e.actions]) for e in res.episodes]


def bare_loop(plan: list[tuple[int, list[int]]]) -> int:
    """The env alone over the planned actions; returns the steps taken."""
    import gymnasium as gym

    env = gym.make("MountainCar-v0")
    steps = 0
    for seed, actions in plan:
        env.reset(seed=seed)
        for a in actions:
            env.step(a)
        steps += len(actions)
    env.close()
    return steps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--demos", type=int, default=10)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="task-eval-") as tmp:
        policy = train(Path(tmp) / "policy", args.demos)
        plan = recorded_actions(policy, args.episodes)
        summary = dockrl_eval(policy, args.episodes)  # warm-up (imports, caches)
        steps = bare_loop(plan)
        times: dict[str, list[float]] = {"dockrl": [], "bare": []}
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            dockrl_eval(policy, args.episodes)
            times["dockrl"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            bare_loop(plan)
            times["bare"].append(time.perf_counter() - t0)
    best = {k: min(v) for k, v in times.items()}
    overhead = (best["dockrl"] - best["bare"]) / best["bare"]
    print(f"MountainCar-v0, {args.episodes} episodes, {steps} steps, "
          f"success {summary['success']}/{summary['episodes']}")  # fmt: skip
    print(f"dockrl evaluate: {best['dockrl']:.3f} s  ({1e6 * best['dockrl'] / steps:.1f} us/step)")
    print(f"bare env.step:   {best['bare']:.3f} s  ({1e6 * best['bare'] / steps:.1f} us/step)")
    print(f"overhead (dockrl - bare) / bare = {overhead:.2f} (goal <= {GOAL}); "
          f"dockrl / bare = {best['dockrl'] / best['bare']:.2f}")  # fmt: skip
    out = {"episodes": args.episodes, "steps": steps, "repeats": args.repeats,
           "success": summary["success"], "dockrl_s": best["dockrl"], "bare_s": best["bare"],
           "overhead": overhead, "ratio": best["dockrl"] / best["bare"],
           "goal_met": overhead <= GOAL}  # fmt: skip
    print(json.dumps(out))


if __name__ == "__main__":
    main()

"""Take-over vs random refinement on a task file's task (default: examples/mountaincar).

Per seed: the task's operator records ``--base-demos`` demonstrations
(teleop-sim, reset seeds from the seed), ingest, discretize with ``--spec``,
then :func:`dockrl.pipeline.refine.task.run_task_refine` with the arms
``takeover,random`` for the whole budget; both arms are evaluated on the same
reset seeds every iteration, so the baseline (``random``: the same number of
demonstrations from fresh reset seeds) is measured in the same run. Prints per
seed each arm's success per iteration, then per arm the mean final success over
the seeds and the mean paired difference take-over - random; last line: one
JSON object. Everything is written to a temporary directory.

    .venv/bin/python bench/refine_task.py [--task examples/mountaincar/task.toml]
        [--spec examples/mountaincar/spec.toml] [--base-demos 2] [--iterations 2]
        [--demos 3] [--episodes 20] [--seeds 0 1 2] [--activation single]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path
from typing import Any

from dockrl.pipeline.refine.loop import RefineConfig
from dockrl.pipeline.refine.options import TaskRefineOptions
from dockrl.pipeline.refine.task import run_task_refine
from dockrl.pipeline.stages.discretize import discretize_dataset
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "mountaincar"


def run_seed(args: argparse.Namespace, seed: int, tmp: Path) -> dict[str, list[float]]:
    """One seed: base demonstrations, then refine; success rate per arm per iteration."""
    rec = tmp / "rec"
    record_demonstrations(
        args.task, rec, TeleopOptions(n_episodes=args.base_demos, seed=seed, until_kept=True)
    )
    ingest([rec], rec / "topic_map.toml", tmp / "ds", IngestOptions(workers=0))
    discretize_dataset(tmp / "ds", tmp / "dsd", args.spec, coverage=False)
    cfg = RefineConfig(
        iterations=args.iterations,
        demos_per_iteration=args.demos,
        eval_episodes=args.episodes,
        seed=seed,
        stop_at_target=False,
    )
    options = TaskRefineOptions(activation=args.activation)
    result, _ = run_task_refine(tmp / "dsd", tmp / "out", cfg, options, hub=tmp / "hub")
    return {arm: [float(r["success_rate"]) for r in result.arm_rows(arm)] for arm in result.arms}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", type=Path, default=EXAMPLE / "task.toml")
    p.add_argument("--spec", type=Path, default=EXAMPLE / "spec.toml")
    p.add_argument("--base-demos", type=int, default=2)
    p.add_argument("--iterations", type=int, default=2)
    p.add_argument("--demos", type=int, default=3)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--activation", default="single")
    args = p.parse_args()
    per_seed: dict[int, dict[str, list[float]]] = {}
    for seed in args.seeds:
        with tempfile.TemporaryDirectory() as tmp:
            per_seed[seed] = run_seed(args, seed, Path(tmp))
        rows = "  ".join(f"{a} {[round(v, 3) for v in s]}" for a, s in per_seed[seed].items())
        print(f"seed {seed}: {rows}", flush=True)
    final = {a: [s[a][-1] for s in per_seed.values()] for a in ("takeover", "random")}
    diffs = [t - r for t, r in zip(final["takeover"], final["random"], strict=True)]
    summary: dict[str, Any] = {
        "task": str(args.task.name),
        "seeds": args.seeds,
        "final_success_mean": {a: sum(v) / len(v) for a, v in final.items()},
        "paired_diff_mean": sum(diffs) / len(diffs),
        "per_seed": per_seed,
    }
    for arm, values in final.items():
        print(f"{arm:>9}: final success mean {summary['final_success_mean'][arm]:.3f} ({values})")
    print(f"takeover - random: mean paired difference {summary['paired_diff_mean']:+.3f}")
    print(json.dumps(summary))


if __name__ == "__main__":
    main()

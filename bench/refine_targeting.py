"""Does refinement pay? Take-over demonstrations vs random ones, over seeds.

Every seed records its own base demonstrations with the simulated
tele-operator, then runs ``dockrl refine`` with the arms (default
``takeover,random``) for the whole budget, every arm and iteration on the
same held-out evaluation starts (``dockrl.experiments.refine_runs``). The
baseline is the ``random`` arm: the same number of demonstrations from
uniformly random starts, measured in the same run. Seeds run in parallel
on the local pool or Ray.

Prints per seed the success of every arm per iteration, then per arm the
final success (mean, 95% t interval over seeds), demonstrations to the
target (mean over the seeds that reached it, per seed), the ratio of
take-over's to random's demonstrations (a seed that never reached it
counts as one batch past the budget), and the paired difference to random
(per seed on the same starts; 95% t interval over seeds, and Newcombe's
over the pooled pairs), the same for false positives, and whether the
issue's goals are met. Last line: one JSON object.

    .venv/bin/python bench/refine_targeting.py [--env dock-forward] [--base-demos 9]
        [--iterations 6] [--demos 5] [--episodes 200] [--seeds 0 1 2 3 4]
        [--arms takeover,random] [--workers 2] [--executor local|ray] [--address ...]
        [--jsonl FILE]            # append each seed's record as its batch finishes
    .venv/bin/python bench/refine_targeting.py --pool FILE [FILE ...]   # summarise saved seeds

``--jsonl`` writes one line per seed (the experiment, the seed's curves and its
final outcomes), a batch of ``--workers`` seeds at a time, so a long run that is
stopped keeps what it finished; ``--pool`` summarises such files as one run
(refusing records of a different experiment; a seed measured twice must agree).
"""

from __future__ import annotations

import argparse
import functools
import json
import time
from pathlib import Path
from typing import Any

from dockrl.executors import EXECUTORS, using_executor
from dockrl.experiments.refine_runs import RefineExperiment, run_refine_seed, summarize_seeds


def _goals(exp: RefineExperiment, summary: dict[str, Any]) -> dict[str, Any]:
    """The issue's goals for the take-over arm against random, with the measured figures."""
    if "takeover" not in exp.arms or "random" not in exp.arms:
        return {}
    d_t = summary["demos_to_target"]["takeover"]
    d_r = summary["demos_to_target"]["random"]
    ratio = d_t["mean_censored"] / d_r["mean_censored"] if d_r["mean_censored"] else None
    diff = summary["paired_difference"]["takeover"]
    fp = summary["paired_difference_false_positive"]["takeover"]
    return {
        "ratio_demos_to_target_takeover_vs_random": ratio,
        "takeover_reaches_target_every_seed": d_t["reached"].split("/")[0]
        == d_t["reached"].split("/")[1],
        "demos_goal_met (ratio <= 0.6, takeover reached in every seed)": bool(
            ratio is not None and ratio <= 0.6 and d_t["mean"] is not None
        )
        and d_t["reached"].split("/")[0] == d_t["reached"].split("/")[1],
        "final_success_goal_met (seed-level 95% interval > 0)": diff["ci95"][0] > 0,
        "final_success_pooled_newcombe_interval_excludes_0": diff["pooled_newcombe_ci95"][0] > 0,
        "false_positives_reduced (seed-level 95% interval < 0)": fp["ci95"][1] < 0,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="dock-forward", choices=["dock-forward", "dock-backward"])
    ap.add_argument("--base-demos", type=int, default=9)
    ap.add_argument("--iterations", type=int, default=6)
    ap.add_argument("--demos", type=int, default=5, help="demonstrations per iteration")
    ap.add_argument("--episodes", type=int, default=200, help="held-out evaluation starts")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--arms", default="takeover,random")
    ap.add_argument("--target", type=float, default=0.9)
    ap.add_argument("--takeover-back", type=int, default=3)
    ap.add_argument("--trials", type=int, default=300)
    ap.add_argument("--activation", default="gaussian", choices=["gaussian", "single"])
    ap.add_argument("--workers", type=int, default=2, help="seeds in parallel")
    ap.add_argument("--executor", default="local", choices=sorted(EXECUTORS))
    ap.add_argument("--address", default=None)
    ap.add_argument("--jsonl", type=Path, default=None, help="append each seed's record here")
    ap.add_argument(
        "--pool", type=Path, nargs="+", default=None, help="summarise these --jsonl files"
    )
    args = ap.parse_args()
    exp = RefineExperiment(
        env=args.env,
        base_demos=args.base_demos,
        iterations=args.iterations,
        demos_per_iteration=args.demos,
        eval_episodes=args.episodes,
        arms=tuple(a.strip() for a in args.arms.split(",") if a.strip()),
        target_success=args.target,
        takeover_back=args.takeover_back,
        trials=args.trials,
        activation=args.activation,
    )

    if args.pool:
        exp, per_seed, seconds = pooled(args.pool)
        report(exp, per_seed, seconds, f"pooled from {len(args.pool)} file(s)")
        return
    t0 = time.perf_counter()
    per_seed = []
    seeds = list(args.seeds)
    with using_executor(args.executor, workers=args.workers, address=args.address) as ex:
        for i in range(0, len(seeds), max(args.workers, 1)):
            batch = seeds[i : i + max(args.workers, 1)]
            t1 = time.perf_counter()
            done = ex.map(functools.partial(run_refine_seed, exp), batch)
            per_seed += done
            if args.jsonl is not None:
                with args.jsonl.open("a", encoding="utf-8") as fh:
                    for s in done:
                        share = (time.perf_counter() - t1) / len(batch)  # of the wall time
                        rec = {"experiment": exp.to_dict(), "seconds": share}
                        fh.write(json.dumps({**rec, **s}) + "\n")
    seconds = time.perf_counter() - t0
    report(exp, per_seed, seconds, f"on {args.executor} with {args.workers} workers")


def pooled(files: list[Path]) -> tuple[RefineExperiment, list[dict[str, Any]], float]:
    """The experiment, per-seed records (by seed) and summed seconds of ``--jsonl`` files."""
    by_seed: dict[int, dict[str, Any]] = {}
    spec: dict[str, Any] | None = None
    seconds = 0.0
    for f in files:
        for n, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
            rec = json.loads(line)
            e = rec.pop("experiment")
            seconds += float(rec.pop("seconds", 0.0))
            if spec is not None and e != spec:
                raise SystemExit(f"{f}:{n}: experiment differs from the first record's")
            spec = e
            old = by_seed.setdefault(int(rec["seed"]), rec)
            if old["arms"] != rec["arms"]:
                raise SystemExit(f"{f}:{n}: seed {rec['seed']} measured twice, differently")
    if spec is None:
        raise SystemExit("--pool: no records")
    fields = {k: v for k, v in spec.items() if k not in ("arms", "cells")}
    exp = RefineExperiment(**fields, arms=tuple(spec["arms"]), cells=tuple(spec["cells"]))
    return exp, [by_seed[k] for k in sorted(by_seed)], seconds


def report(exp: RefineExperiment, per_seed: list[dict[str, Any]], seconds: float, how: str) -> None:
    """Print the per-seed curves, the per-arm summary, the goals and the JSON line."""
    for s in per_seed:
        print(f"seed {s['seed']}: base demos kept {s['base_demos_kept']}")
        for arm, a in s["arms"].items():
            curve = " ".join(f"{r:5.3f}" for r in a["success"])
            fps = " ".join(f"{r:5.3f}" for r in a["false_positive"])
            print(f"  {arm:<13} success {curve}   false positives {fps}")
            print(f"  {'':<13} demos {a['demos_added']}  to {exp.target_success:g}: "
                  f"{a['demos_to_target']}  take-over points {a['takeover_reasons']}")  # fmt: skip
    summary = summarize_seeds(exp, per_seed)
    for arm in exp.arms:
        f = summary["final_success"][arm]
        d = summary["demos_to_target"][arm]
        fp = summary["final_false_positive"][arm]
        print(
            f"{arm:<13} final success {f['mean']:.3f} [{f['ci95'][0]:.3f}, {f['ci95'][1]:.3f}]  "
            f"false positives {fp['mean']:.3f}  demos to {exp.target_success:g}: "
            f"{d['per_seed']} (reached {d['reached']}, mean {d['mean']})"
        )
        if arm in summary["paired_difference"]:
            p = summary["paired_difference"][arm]
            q = summary["paired_difference_false_positive"][arm]
            print(
                f"{'':<13} vs random: success {p['mean']:+.3f} [{p['ci95'][0]:+.3f}, "
                f"{p['ci95'][1]:+.3f}] (pooled Newcombe [{p['pooled_newcombe_ci95'][0]:+.3f}, "
                f"{p['pooled_newcombe_ci95'][1]:+.3f}]); false positives {q['mean']:+.3f} "
                f"[{q['ci95'][0]:+.3f}, {q['ci95'][1]:+.3f}]"
            )
    goals = _goals(exp, summary)
    for key, value in goals.items():
        print(f"{key}: {value}")
    print(f"{seconds:.1f} s {how}")
    print(
        json.dumps(
            {
                "experiment": exp.to_dict(),
                "seeds": [s["seed"] for s in per_seed],
                **summary,
                "goals": goals,
                "per_seed": [
                    {
                        "seed": s["seed"],
                        "arms": {
                            a: {k: v for k, v in x.items() if k != "final_outcomes"}
                            for a, x in s["arms"].items()
                        },
                    }
                    for s in per_seed
                ],
                "seconds": seconds,
            }
        )
    )


if __name__ == "__main__":
    main()

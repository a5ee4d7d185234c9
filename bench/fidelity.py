"""Docking fidelity: the reproduce protocol's figures for one simulator configuration.

Runs ``reproduce_docking`` (tele-operated demos -> ingest -> discretize ->
train single / Gaussian -> evaluate, 200 test trials by default) for each
table and seed, and prints per run and pooled over the seeds, per arm:
success, false positives, success + false positive, aborts by reason, mean
steps on success, with 95% Wilson intervals of the pooled rates. Each
change of ``docs/fidelity.md`` is measured with the same command before and
after (``--label`` names the configuration in the JSON line).

    PYTHONPATH=$PWD .venv/bin/python bench/fidelity.py --tables table3 table2 \\
        --seeds 0 1 2 3 --test-trials 200 [--jobs 2] [--label before] [--jsonl out.jsonl]

Last line: one JSON object (also appended to ``--jsonl``).
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from dockrl.evaluation.metrics import wilson_interval
from dockrl.experiments.table23 import ARMS, PROTOCOLS, reproduce_docking


def one_run(table: str, seed: int, test_trials: int) -> dict[str, Any]:
    t0 = time.perf_counter()
    res = reproduce_docking(table, test_trials=test_trials, seed=seed)
    out: dict[str, Any] = {"table": table, "seed": seed}
    for arm in ARMS:
        s = res.arms[arm]
        out[arm] = {
            "success": s["success"],
            "false_positive": s["false_positive"],
            "aborted": s["aborted"],
            "abort_reasons": s["abort_reasons"],
            "episodes": s["episodes"],
            "mean_steps_success": s["mean_steps_success"],
        }
    out["demos"] = {k: res.demos[k] for k in ("kept", "attempts", "mean_steps_kept")}
    out["seconds"] = round(time.perf_counter() - t0, 1)
    return out


def _rate(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n)
    return f"{k}/{n} = {k / n:.3f} [{lo:.2f}, {hi:.2f}]"


def pooled(runs: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for arm in ARMS:
        n = sum(r[arm]["episodes"] for r in runs)
        succ = sum(r[arm]["success"] for r in runs)
        fp = sum(r[arm]["false_positive"] for r in runs)
        reasons: Counter[str] = Counter()
        for r in runs:
            reasons.update(r[arm]["abort_reasons"])
        steps = [
            (r[arm]["mean_steps_success"], r[arm]["success"]) for r in runs if r[arm]["success"]
        ]
        mean = sum(m * k for m, k in steps) / max(sum(k for _, k in steps), 1)
        out[arm] = {
            "episodes": n,
            "success": succ,
            "false_positive": fp,
            "success_or_fp": succ + fp,
            "aborted": n - succ - fp,
            "abort_reasons": dict(sorted(reasons.items())),
            "success_ci": list(wilson_interval(succ, n)),
            "success_or_fp_ci": list(wilson_interval(succ + fp, n)),
            "mean_steps_success": round(mean, 2),
            "per_seed_success": [r[arm]["success"] for r in runs],
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--tables", nargs="+", default=["table3", "table2"], choices=sorted(PROTOCOLS))
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--test-trials", type=int, default=200)
    ap.add_argument("--jobs", type=int, default=1, help="processes (one run each)")
    ap.add_argument("--label", default="")
    ap.add_argument("--jsonl", type=Path, default=None)
    args = ap.parse_args()
    t0 = time.perf_counter()
    jobs = [(t, s) for t in args.tables for s in args.seeds]
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        futs = [pool.submit(one_run, t, s, args.test_trials) for t, s in jobs]
        runs = [f.result() for f in futs]
    summary: dict[str, Any] = {"label": args.label, "test_trials": args.test_trials}
    summary["seeds"] = args.seeds
    for table in args.tables:
        mine = [r for r in runs if r["table"] == table]
        for r in mine:
            cells = "; ".join(
                f"{arm} {r[arm]['success']} ok {r[arm]['false_positive']} fp "
                f"{r[arm]['abort_reasons']}"
                for arm in ARMS
            )
            print(f"{table} seed {r['seed']} ({r['seconds']} s): {cells}")
        pool_ = pooled(mine)
        for arm in ARMS:
            p = pool_[arm]
            n = p["episodes"]
            print(
                f"{table} {arm:>8} [{args.label}]: success {_rate(p['success'], n)}; "
                f"false pos. {p['false_positive']}; success+fp {_rate(p['success_or_fp'], n)}; "
                f"aborts {p['abort_reasons']}; steps on success {p['mean_steps_success']}"
            )
        summary[table] = {"pooled": pool_, "runs": mine}
    summary["seconds"] = round(time.perf_counter() - t0, 1)
    line = json.dumps(summary)
    if args.jsonl is not None:
        with args.jsonl.open("a", encoding="utf-8") as fh:
            fh.write(line + "\n")
    print(line)


if __name__ == "__main__":
    main()

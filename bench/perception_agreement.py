"""Closed-loop agreement of the two perception modes (analytic vs rendered), paired.

Per table and seed: the reproduce protocol's demonstrations (recorded with
``--demo-perception``, default analytic) -> ingest -> discretize -> train
single and Gaussian (``reproduce_docking`` with a work directory); then each
policy is evaluated in *both* perception modes on the same test seeds, hence
the same start poses and the same actuation-noise streams. Per table and
arm it prints each mode's success and false-positive rate over all seeds
and the paired difference (analytic - rendered, per start) with its 95 %
interval (normal approximation on the per-start differences). Last line:
one JSON object::

    {"table3": {"gaussian": {"analytic": 0.9, "rendered": 0.88, "diff": 0.02,
                "diff_ci": [lo, hi], "fp_analytic": ..., "fp_rendered": ...,
                "fp_diff_ci": [lo, hi], "episodes": 800}, ...}, ...}

    nice -n 10 .venv/bin/python bench/perception_agreement.py --tables table3 table2 \\
        --seeds 0 1 2 3 --test-trials 200 --workers 2
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from dockrl.experiments.table23 import ARMS, PROTOCOLS, reproduce_docking
from dockrl.pipeline.stages.evaluate import evaluate

MODES = ("analytic", "rendered")


def test_seed(seed: int) -> int:
    """The reproduce protocol's test seed for ``seed`` (``table23._run``)."""
    return int(np.random.SeedSequence(seed).spawn(3)[2].generate_state(1)[0])


def one_seed(table: str, seed: int, n: int, workers: int, demo_mode: str) -> dict[str, Any]:
    """Outcome lists per arm and mode for one table and seed."""
    proto = PROTOCOLS[table]
    t0 = time.perf_counter()
    out: dict[str, Any] = {"table": table, "seed": seed}
    with tempfile.TemporaryDirectory(prefix=f"agree-{table}-") as tmp:
        root = Path(tmp)
        reproduce_docking(table, test_trials=1, seed=seed, perception=demo_mode, workdir=root)
        for arm in ARMS:
            out[arm] = {}
            for mode in MODES:
                res = evaluate(
                    root / f"policy-{arm}", proto.env, n, seed=test_seed(seed),
                    workers=workers if mode == "rendered" else 1, perception=mode,
                )  # fmt: skip
                out[arm][mode] = [rec.outcome for rec in res.result.episodes]
                out[arm][f"{mode}_starts"] = [rec.start for rec in res.result.episodes]
    out["seconds"] = round(time.perf_counter() - t0, 1)
    return out


def paired(a: list[float], b: list[float]) -> tuple[float, float, float]:
    """Mean of ``a - b`` and its 95 % interval (normal approximation)."""
    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    mean = float(d.mean())
    half = 1.96 * float(d.std(ddof=1)) / math.sqrt(len(d)) if len(d) > 1 else math.inf
    return mean, mean - half, mean + half


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Per arm: each mode's rates and the paired differences."""
    out: dict[str, Any] = {}
    for arm in ARMS:
        outcomes = {m: [o for r in runs for o in r[arm][m]] for m in MODES}
        row: dict[str, Any] = {"episodes": len(outcomes["analytic"])}
        for key, label in (("success", ""), ("false_positive", "fp_")):
            hits = {m: [float(o == key) for o in outcomes[m]] for m in MODES}
            for m in MODES:
                row[f"{label}{m}"] = round(float(np.mean(hits[m])), 4)
            diff, lo, hi = paired(hits["analytic"], hits["rendered"])
            row[f"{label}diff"] = round(diff, 4)
            row[f"{label}diff_ci"] = [round(lo, 4), round(hi, 4)]
        out[arm] = row
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--tables", nargs="+", default=["table3", "table2"], choices=sorted(PROTOCOLS))
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--test-trials", type=int, default=200)
    ap.add_argument("--workers", type=int, default=1, help="processes for rendered episodes")
    ap.add_argument("--demo-perception", choices=MODES, default="analytic")
    ap.add_argument("--jsonl", type=Path, default=None, help="append each seed's outcomes here")
    ap.add_argument(
        "--pool", type=Path, default=None, help="only summarise the runs of a --jsonl file"
    )
    args = ap.parse_args()
    t0 = time.perf_counter()
    summary: dict[str, Any] = {}
    stored: list[dict[str, Any]] = []
    if args.pool is not None:
        lines = args.pool.read_text(encoding="utf-8").splitlines()
        stored = [json.loads(line) for line in lines if line.strip()]
        args.tables = sorted({r["table"] for r in stored}, reverse=True)
        args.seeds = sorted({r["seed"] for r in stored})
        args.test_trials = sorted({len(r[ARMS[0]]["analytic"]) for r in stored})
    for table in args.tables:
        runs = []
        for seed in args.seeds:
            if args.pool is not None:
                runs += [r for r in stored if r["table"] == table and r["seed"] == seed]
                continue
            run = one_seed(table, seed, args.test_trials, args.workers, args.demo_perception)
            same = all(run[a]["analytic_starts"] == run[a]["rendered_starts"] for a in ARMS)
            if not same:
                raise SystemExit(f"{table} seed {seed}: the two modes started from different poses")
            runs.append(run)
            cells = "; ".join(
                f"{arm} ok a/r {run[arm]['analytic'].count('success')}/"
                f"{run[arm]['rendered'].count('success')} fp a/r "
                f"{run[arm]['analytic'].count('false_positive')}/"
                f"{run[arm]['rendered'].count('false_positive')}"
                for arm in ARMS
            )
            print(f"{table} seed {seed} ({run['seconds']} s): {cells}", flush=True)
            if args.jsonl is not None:
                slim = {k: v for k, v in run.items() if k not in ARMS}
                slim["demo_perception"] = args.demo_perception
                slim.update({a: {m: run[a][m] for m in MODES} for a in ARMS})
                with args.jsonl.open("a", encoding="utf-8") as fh:
                    fh.write(json.dumps(slim) + "\n")
        summary[table] = summarise(runs)
        for arm in ARMS:
            r = summary[table][arm]
            print(
                f"{table} {arm:>8} ({r['episodes']} paired starts): success analytic "
                f"{r['analytic']:.3f} rendered {r['rendered']:.3f} diff {r['diff']:+.3f} "
                f"[{r['diff_ci'][0]:+.3f}, {r['diff_ci'][1]:+.3f}]; false pos. analytic "
                f"{r['fp_analytic']:.3f} rendered {r['fp_rendered']:.3f} diff {r['fp_diff']:+.3f} "
                f"[{r['fp_diff_ci'][0]:+.3f}, {r['fp_diff_ci'][1]:+.3f}]",
                flush=True,
            )
    summary["protocol"] = {
        "seeds": args.seeds,
        "test_trials": args.test_trials,
        "demo_perception": args.demo_perception,
        "seconds": round(time.perf_counter() - t0, 1),
    }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()

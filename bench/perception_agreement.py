"""Closed-loop agreement of the two perception modes (analytic vs rendered), paired.

Per table and seed: the reproduce protocol's demonstrations (recorded with
``--demo-perception``, default analytic) -> ingest -> discretize -> train
single and Gaussian (``reproduce_docking`` with a work directory); then each
policy is evaluated in *both* perception modes on the same test seeds, hence
the same start poses and the same actuation-noise streams. Per table and
arm it prints each mode's success and false-positive rate over all seeds
and the paired difference (analytic - rendered, per start) with its 95 %
interval (normal approximation on the per-start differences).
``--modes`` adds ``analytic-old`` (the surrogate before issue 22: 0.5 px
fresh corner noise per frame, no size bias) and ``analytic-prev`` (issue 22's
first round: a mean size bias and random aliasing, no row snapping) and
``analytic-r2`` (its second round: row snapping with a threshold growing with
the height, corners projected from the panel face) on the same policies and
starts;
``--pool FILE`` summarises the per-seed lines of ``--jsonl`` files (a mode
measured in a separate run of the same table and seed is merged in: the
demonstrations and policies are a pure function of the seed). Last line:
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

from dockrl.evaluation.envs.docking.analytic import OLD_MODEL, ROW_SNAP_MODEL, SIZE_BIAS_MODEL
from dockrl.evaluation.rollouts import evaluate_policy
from dockrl.experiments.table23 import ARMS, PROTOCOLS, reproduce_docking
from dockrl.pipeline.stages.evaluate import EvaluateOptions, evaluate, load_policy

MODES = ("analytic", "rendered")
#: extra analytic models, by mode name: before issue 22, and issue 22's first round
EXTRA_MODELS = {
    "analytic-old": OLD_MODEL,
    "analytic-prev": SIZE_BIAS_MODEL,
    "analytic-r2": ROW_SNAP_MODEL,
}
ALL_MODES = (*MODES, *EXTRA_MODELS)


def outcomes(policy_dir: Path, env: str, n: int, seed: int, mode: str, workers: int) -> Any:
    """The evaluated episodes of one policy in one perception mode."""
    if mode in EXTRA_MODELS:
        kwargs = {"perception": "analytic", "analytic_model": EXTRA_MODELS[mode]}
        return evaluate_policy(load_policy(policy_dir), env, n, seed=seed, env_kwargs=kwargs)
    w = workers if mode == "rendered" else 1
    return evaluate(
        policy_dir, env, EvaluateOptions(episodes=n, seed=seed, workers=w, perception=mode)
    ).result


def test_seed(seed: int) -> int:
    """The reproduce protocol's test seed for ``seed`` (``table23._run``)."""
    return int(np.random.SeedSequence(seed).spawn(3)[2].generate_state(1)[0])


def one_seed(
    table: str, seed: int, n: int, workers: int, demo_mode: str, modes: list[str]
) -> dict[str, Any]:
    """Outcome lists per arm and mode for one table and seed."""
    proto = PROTOCOLS[table]
    t0 = time.perf_counter()
    out: dict[str, Any] = {"table": table, "seed": seed}
    with tempfile.TemporaryDirectory(prefix=f"agree-{table}-") as tmp:
        root = Path(tmp)
        reproduce_docking(table, test_trials=1, seed=seed, perception=demo_mode, workdir=root)
        for arm in ARMS:
            out[arm] = {}
            for mode in modes:
                res = outcomes(root / f"policy-{arm}", proto.env, n, test_seed(seed), mode, workers)
                out[arm][mode] = [rec.outcome for rec in res.episodes]
                out[arm][f"{mode}_starts"] = [rec.start for rec in res.episodes]
    out["seconds"] = round(time.perf_counter() - t0, 1)
    return out


def paired(a: list[float], b: list[float]) -> tuple[float, float, float]:
    """Mean of ``a - b`` and its 95 % interval (normal approximation)."""
    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    mean = float(d.mean())
    half = 1.96 * float(d.std(ddof=1)) / math.sqrt(len(d)) if len(d) > 1 else math.inf
    return mean, mean - half, mean + half


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Per arm: each mode's rates and the paired differences to ``rendered``."""
    out: dict[str, Any] = {}
    for arm in ARMS:
        have = [m for m in ALL_MODES if all(m in r[arm] for r in runs)]
        eps = {m: [o for r in runs for o in r[arm][m]] for m in have}
        row: dict[str, Any] = {"episodes": len(eps["rendered"]) if "rendered" in eps else 0}
        for key, label in (("success", ""), ("false_positive", "fp_")):
            hits = {m: [float(o == key) for o in eps[m]] for m in have}
            for m in have:
                row[f"{label}{m}"] = round(float(np.mean(hits[m])), 4)
            for m in [m for m in have if m != "rendered" and "rendered" in have]:
                diff, lo, hi = paired(hits[m], hits["rendered"])
                tag = "" if m == "analytic" else m.split("-")[1] + "_"
                row[f"{label}{tag}diff"] = round(diff, 4)
                row[f"{label}{tag}diff_ci"] = [round(lo, 4), round(hi, 4)]
        out[arm] = row
    return out


def merged(stored: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One run per (table, seed), the modes of all its lines merged."""
    by_key: dict[tuple[str, int], dict[str, Any]] = {}
    for r in stored:
        run = by_key.setdefault((r["table"], r["seed"]), {"table": r["table"], "seed": r["seed"]})
        for arm in ARMS:
            run.setdefault(arm, {}).update(r[arm])
    return list(by_key.values())


def show(table: str, arm: str, r: dict[str, Any]) -> None:
    """One line per measure: each mode's rate, the paired differences to rendered."""
    for label, name in (("", "success"), ("fp_", "false pos.")):
        cells = [f"{m} {r[label + m]:.3f}" for m in ALL_MODES if label + m in r]
        for tag, who in (("", "analytic"), *((m.split("-")[1] + "_", m) for m in EXTRA_MODELS)):
            key = f"{label}{tag}diff"
            if key in r:
                lo, hi = r[key + "_ci"]
                cells.append(f"{who} - rendered {r[key]:+.3f} [{lo:+.3f}, {hi:+.3f}]")
        print(f"{table} {arm:>8} {name} ({r['episodes']} paired starts): " + "; ".join(cells))


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--tables", nargs="+", default=["table3", "table2"], choices=sorted(PROTOCOLS))
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--test-trials", type=int, default=200)
    ap.add_argument("--workers", type=int, default=1, help="processes for rendered episodes")
    ap.add_argument("--demo-perception", choices=MODES, default="analytic")
    ap.add_argument("--modes", nargs="+", choices=ALL_MODES, default=list(MODES))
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
        stored = merged([json.loads(line) for line in lines if line.strip()])
        args.tables = sorted({r["table"] for r in stored}, reverse=True)
        args.seeds = sorted({r["seed"] for r in stored})
        args.test_trials = sorted({len(r[ARMS[0]]["analytic"]) for r in stored})
    for table in args.tables:
        runs = []
        for seed in args.seeds:
            if args.pool is not None:
                runs += [r for r in stored if r["table"] == table and r["seed"] == seed]
                continue
            run = one_seed(
                table, seed, args.test_trials, args.workers, args.demo_perception, args.modes
            )
            first = args.modes[0]
            same = all(
                run[a][f"{m}_starts"] == run[a][f"{first}_starts"] for a in ARMS for m in args.modes
            )
            if not same:
                raise SystemExit(f"{table} seed {seed}: the two modes started from different poses")
            runs.append(run)
            cells = "; ".join(
                f"{arm} {m} ok {run[arm][m].count('success')} fp "
                f"{run[arm][m].count('false_positive')}"
                for arm in ARMS
                for m in args.modes
            )
            print(f"{table} seed {seed} ({run['seconds']} s): {cells}", flush=True)
            if args.jsonl is not None:
                slim = {k: v for k, v in run.items() if k not in ARMS}
                slim["demo_perception"] = args.demo_perception
                slim.update({a: {m: run[a][m] for m in args.modes} for a in ARMS})
                with args.jsonl.open("a", encoding="utf-8") as fh:
                    fh.write(json.dumps(slim) + "\n")
        summary[table] = summarise(runs)
        for arm in ARMS:
            show(table, arm, summary[table][arm])
    summary["protocol"] = {
        "seeds": args.seeds,
        "test_trials": args.test_trials,
        "demo_perception": args.demo_perception,
        "seconds": round(time.perf_counter() - t0, 1),
    }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()

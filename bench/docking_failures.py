"""Why docking policies fail: a breakdown of the reproduce protocol's test episodes.

Runs ``reproduce_docking`` (tele-operated demos -> ingest -> discretize ->
train single / Gaussian -> evaluate) in a temporary work directory, then
reads both arms' ``trajectories.jsonl`` and reports per arm:

* outcomes and abort reasons;
* the fraction of visited test states whose cell was never demonstrated,
  and whose action units are all zero (an unlearnt state: the policy acts
  at random there);
* the true pose error (dx, dy cm, dyaw deg) where false positives fired and
  where aborted episodes ended;
* the expert tele-operator (no operator noise) from the same start poses
  (the baseline: ratio = policy success / expert success).

Last line: one JSON object.

    .venv/bin/python bench/docking_failures.py --table table3 [--test-trials 200] [--seeds 0 1 2]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from dockrl.evaluation.envs.docking.scenario import Scenario
from dockrl.evaluation.envs.docking.teleop import ExpertOperator, OperatorNoise
from dockrl.evaluation.tasks.registry import get_task
from dockrl.experiments.table23 import PROTOCOLS, reproduce_docking
from dockrl.training.policy import Policy


def _demo_cells(root: Path) -> set[tuple[int, ...]]:
    import pyarrow.parquet as pq

    cells: set[tuple[int, ...]] = set()
    for f in sorted((root / "discrete").rglob("*.parquet")):
        if "data" not in f.parts:
            continue
        table = pq.read_table(f)
        if "observation.state_bins" not in table.column_names:
            continue
        bins = np.array(table.column("observation.state_bins").to_pylist(), dtype=np.int64)
        for row in np.atleast_2d(bins):
            cells.add(tuple(int(v) for v in row))
    return cells


def _pose_err(scn: Scenario, pose: list[float]) -> list[float]:
    dx, dy, dyaw = scn.pose_error((pose[0], pose[1], pose[2]))
    return [round(100 * dx, 1), round(100 * dy, 1), round(float(np.degrees(dyaw)), 1)]


def analyse_arm(root: Path, arm: str, scn: Scenario) -> dict[str, Any]:
    policy = Policy.load(root / f"policy-{arm}")
    demo = _demo_cells(root)
    recs = [json.loads(line) for line in (root / f"eval-{arm}" / "trajectories.jsonl").open()]
    reasons: Counter[str] = Counter()
    visits = unseen = zero = 0
    fp_err: list[list[float]] = []
    abort_err: list[list[float]] = []
    near = 0
    for r in recs:
        reasons[r["outcome"] + (f":{r['abort_reason']}" if r["abort_reason"] else "")] += 1
        for s in r["perceived"][:-1]:
            state = np.array([np.nan if v is None else v for v in s], dtype=np.float64)
            cell = tuple(int(v) for v in policy.bins(state))
            visits += 1
            unseen += cell not in demo
            zero += bool(np.all(policy.q_values(state) == 0))
        if r["outcome"] == "false_positive":
            fp_err.append(_pose_err(scn, r["true_poses"][-1]))
        elif r["outcome"] == "aborted":
            abort_err.append(_pose_err(scn, r["true_poses"][-1]))
            # within 5 cm (two steps) of the goal depth when the episode ended
            near += abs(abort_err[-1][0]) <= 5.0
    n = len(recs)
    fp = np.abs(np.array(fp_err)) if fp_err else np.zeros((0, 3))
    return {
        "episodes": n,
        "success": reasons["success"],
        "outcomes": dict(reasons),
        "demo_cells": len(demo),
        "visited_states": visits,
        "frac_visits_undemonstrated": round(unseen / max(visits, 1), 3),
        "frac_visits_all_zero": round(zero / max(visits, 1), 3),
        "fp_median_abs_err_cm_cm_deg": np.median(fp, axis=0).round(1).tolist() if fp.size else None,
        "fp_examples": fp_err[:5],
        "aborted_within_5cm_of_goal_depth": near,
        "abort_end_examples": abort_err[:5],
    }


def expert(env_name: str, seeds: list[int]) -> dict[str, Any]:
    import gymnasium as gym

    env = gym.make(get_task(env_name, docking=True).gym_id).unwrapped
    op = ExpertOperator(env.scenario, noise=OperatorNoise(0.0))
    rng = np.random.default_rng(0)
    out: Counter[str] = Counter()
    for s in seeds:
        _, info = env.reset(seed=s)
        while True:
            a, _ = op.act(info["true_pose"], rng)
            _, _, term, trunc, info = env.step(a)
            if term or trunc:
                break
        out[info["outcome"] + (f":{info['abort_reason']}" if info["abort_reason"] else "")] += 1
    return {"success": out["success"], "outcomes": dict(out)}


def one_seed(table: str, test_trials: int, seed: int) -> dict[str, Any]:
    proto = PROTOCOLS[table]
    scn = get_task(proto.env, docking=True).scenario
    with tempfile.TemporaryDirectory(prefix="dockrl-failures-") as tmp:
        root = Path(tmp)
        res = reproduce_docking(table, test_trials=test_trials, seed=seed, workdir=root)
        out: dict[str, Any] = {"seed": seed}
        keys = ("kept", "attempts", "outcomes", "mean_steps_kept")
        out["demos"] = {k: res.demos[k] for k in keys}
        for arm in ("single", "gaussian"):
            out[arm] = analyse_arm(root, arm, scn)
        with (root / "eval-gaussian" / "trajectories.jsonl").open() as fh:
            seeds = [int(json.loads(line)["seed"]) for line in fh]
    out["expert"] = expert(proto.env, seeds)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", default="table3", choices=sorted(PROTOCOLS))
    ap.add_argument("--test-trials", type=int, default=200)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    args = ap.parse_args()
    t0 = time.perf_counter()
    runs = []
    for seed in args.seeds:
        out = one_seed(args.table, args.test_trials, seed)
        runs.append(out)
        base = max(out["expert"]["success"], 1)
        print(
            f"seed {seed}: demos {out['demos']['outcomes']}, "
            f"{out['demos']['mean_steps_kept']:.1f} steps"
        )
        for arm in ("single", "gaussian"):
            a = out[arm]
            print(
                f"  {arm:>8}: {a['success']}/{a['episodes']} success (ratio to expert "
                f"{a['success'] / base:.2f}); {a['outcomes']}; aborted near the goal depth "
                f"{a['aborted_within_5cm_of_goal_depth']}; visits undemonstrated "
                f"{a['frac_visits_undemonstrated']:.1%}, all-zero {a['frac_visits_all_zero']:.1%}; "
                f"FP median |dx, dy, dyaw| {a['fp_median_abs_err_cm_cm_deg']}"
            )
        print(
            f"    expert: {out['expert']['success']}/{args.test_trials} {out['expert']['outcomes']}"
        )
    total = {
        arm: int(sum(r[arm]["success"] for r in runs)) for arm in ("single", "gaussian", "expert")
    }
    fps = {
        arm: int(sum(r[arm]["outcomes"].get("false_positive", 0) for r in runs))
        for arm in ("single", "gaussian", "expert")
    }
    n = args.test_trials * len(runs)
    print(f"over seeds {args.seeds}: success {total} of {n}, false positives {fps}")
    summary = {"table": args.table, "test_trials": args.test_trials, "seeds": args.seeds}
    summary.update(success=total, false_positive=fps, episodes=n, runs=runs)
    summary["seconds"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(summary))


if __name__ == "__main__":
    main()

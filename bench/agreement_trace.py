"""Where the two perception modes part along paired episodes (one table, seed and arm).

``bench/perception_agreement.py`` counts outcomes; this replays one of its
(table, seed, arm) cells with the trajectories kept and asks where paired
episodes part. The reproduce protocol's demonstrations and policies
(``reproduce_docking``, analytic demonstrations), then ``--test-trials``
episodes of the policy in each mode from the same test seed (the same starts
and noise streams). It prints

* the outcome of every discordant pair (analytic vs rendered, with the abort
  reason);
* up to the step where the two modes' actions first differ: the share of
  steps whose perceived values agree (each state variable within
  ``--tol``), and the steps where one mode detects a marker the other does
  not, per mode (a NaN component);
* per discordant pair the first different action and both modes' perceived
  state at that step;
* at the true poses of the rendered episodes: the small markers' apparent
  heights, the analytic model against the renderer (noise-free; backward with
  the head centred on the markers, forward at pan 0), per height band: share within 0.1 px, mean and
  spread of the difference.

Last line: one JSON object.

    nice -n 10 .venv/bin/python bench/agreement_trace.py --table table2 --seed 3 --arm gaussian
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
from perception_agreement import test_seed
from row_snap import heights

from dockrl.evaluation.envs.docking.analytic import AnalyticPerception
from dockrl.evaluation.envs.docking.aruco import RenderedPerception
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.perception import (
    BACKWARD_NAMES,
    FORWARD_NAMES,
    centred_pan,
)
from dockrl.evaluation.rollouts import evaluate_policy
from dockrl.experiments.table23 import ARMS, PROTOCOLS, reproduce_docking
from dockrl.pipeline.stages.evaluate import load_policy

MODES = ("analytic", "rendered")
#: state variable names per table
NAMES = {"table2": BACKWARD_NAMES, "table3": FORWARD_NAMES}
#: height bands (px at 320 px width) of the per-pose comparison
BANDS = ((0, 20), (20, 30), (30, 40), (40, 60), (60, 1000))


def episodes(table: str, seed: int, arm: str, n: int, workers: int) -> dict[str, list[Any]]:
    """The arm's policy evaluated in both modes (trajectories kept), by mode."""
    with tempfile.TemporaryDirectory(prefix=f"trace-{table}-") as tmp:
        root = Path(tmp)
        reproduce_docking(table, test_trials=1, seed=seed, perception="analytic", workdir=root)
        policy = load_policy(root / f"policy-{arm}")
        return {
            mode: evaluate_policy(
                policy,
                PROTOCOLS[table].env,
                n,
                seed=test_seed(seed),
                workers=workers if mode == "rendered" else 1,
                env_kwargs={"perception": mode},
            ).episodes
            for mode in MODES
        }


def first_split(a: Any, b: Any) -> int:
    """Index of the first step whose actions differ (the shorter length if none)."""
    pairs = zip(a.actions, b.actions, strict=False)
    return next(
        (i for i, (x, y) in enumerate(pairs) if x != y), min(len(a.actions), len(b.actions))
    )


def _missing(v: float | None) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def paired_steps(
    eps: dict[str, list[Any]], tol: list[float], names: tuple[str, ...]
) -> dict[str, Any]:
    """Agreement of the perceived states up to each pair's first different action."""
    close = np.zeros(len(tol))
    both = 0
    lost: Counter[str] = Counter()
    steps = 0
    for a, b in zip(eps["analytic"], eps["rendered"], strict=True):
        for i in range(first_split(a, b) + 1):
            pa, pb = a.perceived[i], b.perceived[i]
            steps += 1
            for j, (x, y) in enumerate(zip(pa, pb, strict=True)):
                if _missing(x) != _missing(y):
                    lost[f"{names[j]} seen only {'analytic' if _missing(y) else 'rendered'}"] += 1
            if any(_missing(x) for x in (*pa, *pb)):
                continue
            both += 1
            close += np.abs(np.subtract(pa, pb, dtype=np.float64)) <= tol
    return {
        "steps": steps,
        "steps_all_seen": both,
        "within_tol": dict(zip(names, (close / max(both, 1)).round(3).tolist(), strict=True)),
        "detection_disagreements": dict(lost),
    }


def discordant(eps: dict[str, list[Any]]) -> list[dict[str, Any]]:
    """One row per pair whose outcomes differ."""
    rows = []
    for a, b in zip(eps["analytic"], eps["rendered"], strict=True):
        if a.outcome == b.outcome:
            continue
        k = first_split(a, b)
        row: dict[str, Any] = {
            "index": a.index,
            "analytic": a.outcome if a.abort_reason is None else f"{a.outcome}:{a.abort_reason}",
            "rendered": b.outcome if b.abort_reason is None else f"{b.outcome}:{b.abort_reason}",
            "split_step": k,
        }
        if k < min(len(a.actions), len(b.actions)):
            row["actions"] = [a.actions[k], b.actions[k]]
            row["perceived"] = [a.perceived[k], b.perceived[k]]
        rows.append(row)
    return rows


def heights_by_band(poses: set[tuple[float, ...]], track_head: bool) -> dict[str, Any]:
    """Small-marker heights, analytic model - renderer, at ``poses`` (noise-free; the
    head centred on the markers when ``track_head``, as backward docking does, else 0)."""
    cam = CameraModel()
    rendered, analytic = RenderedPerception(cam), AnalyticPerception(cam)
    rows = []
    for pose in sorted(poses):
        p = (pose[0], pose[1], pose[2])
        pan = centred_pan(p) if track_head else 0.0
        dr, da = rendered.detect(p, pan, None), analytic.visible(p, pan)
        for k in set(dr) & set(da) - {0}:
            rows.append((heights(dr[k]), heights(da[k]) - heights(dr[k])))
    rendered.close()
    arr = np.array(rows, dtype=np.float64).reshape(-1, 2)
    out: dict[str, Any] = {"poses": len(poses), "markers": len(arr)}
    for lo, hi in BANDS:
        d = arr[(arr[:, 0] >= lo) & (arr[:, 0] < hi), 1]
        if len(d):
            out[f"{lo}-{hi}px"] = {
                "markers": len(d),
                "within_0.1": round(float(np.mean(np.abs(d) < 0.1)), 3),
                "mean": round(float(d.mean()), 3),
                "sd": round(float(d.std()), 3),
            }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--table", choices=sorted(PROTOCOLS), default="table2")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--arm", choices=ARMS, default="gaussian")
    ap.add_argument("--test-trials", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2, help="processes for rendered episodes")
    ap.add_argument(
        "--tol", type=float, nargs=3, default=[0.05, 0.05, 0.01], help="per state variable"
    )
    args = ap.parse_args()
    t0 = time.perf_counter()
    eps = episodes(args.table, args.seed, args.arm, args.test_trials, args.workers)
    ok = {m: sum(e.outcome == "success" for e in eps[m]) for m in MODES}
    print(f"success analytic {ok['analytic']} / rendered {ok['rendered']} of {args.test_trials}")
    pairs = discordant(eps)
    print(
        "discordant pairs (analytic, rendered):",
        dict(Counter((r["analytic"], r["rendered"]) for r in pairs)),
    )
    steps = paired_steps(eps, args.tol, tuple(NAMES[args.table]))
    print(f"paired steps up to the first different action: {steps}")
    for r in pairs:
        print(
            f"  episode {r['index']}: {r['analytic']} / {r['rendered']}, split at step "
            f"{r['split_step']} {r.get('actions', '(same actions)')} {r.get('perceived', '')}"
        )
    poses = {tuple(p) for e in eps["rendered"] for p in e.true_poses}
    bands = heights_by_band(poses, track_head=args.table == "table2")
    print(f"small-marker heights, analytic - rendered, at the rendered episodes' poses: {bands}")
    print(
        json.dumps(
            {
                "protocol": vars(args) | {"seconds": round(time.perf_counter() - t0, 1)},
                "success": ok,
                "discordant": pairs,
                "paired_steps": steps,
                "heights": bands,
            }
        )
    )


if __name__ == "__main__":
    main()

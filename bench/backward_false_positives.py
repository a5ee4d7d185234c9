"""Backward docking's false positives, decomposed at their end poses.

Per seed: the Table 2 protocol (``reproduce_docking("table2")``, analytic
perception unless ``--perception``) with ``--test-trials`` test trials; for
every test episode that ended ``false_positive`` (the perceived state in the
goal cell, the true pose not on the contacts) it asks at the true end pose:

* ``noise_free_in_cell``: the noise-free state there -- the default analytic
  perception's image of the pose without frame-to-frame noise (its row
  snapping and column aliasing are functions of the pose, as the camera's
  are; ``analytic.EXACT_MODEL`` would be pure geometry), the head centred on
  the markers (no tracking or encoder error) -- is in the goal cell too: the
  state space cannot tell this pose from contact;
* ``by_noise``: the noise-free state is not in the goal cell: perception /
  encoder noise put the perceived state there.

Beside it, from the same test starts, the expert tele-operator (true pose,
no suboptimal keys; it stops where the goal test fires, as the policy does)
and the tele-operator of the demonstrations (its discarded attempts that
ended false positive). Pose errors (dx, dy cm, dyaw deg) of the false
positives: median |.| per class. Last line: one JSON object.

    nice -n 10 .venv/bin/python bench/backward_false_positives.py --seeds 0 1 --test-trials 200
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from dockrl.evaluation.envs.docking.analytic import AnalyticPerception
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.envs import DockBackwardEnv
from dockrl.evaluation.envs.docking.perception import (
    backward_goal,
    backward_state,
    centred_pan,
)
from dockrl.evaluation.envs.docking.teleop import ExpertOperator, OperatorNoise, teleoperate
from dockrl.experiments.table23 import ARMS, reproduce_docking

CAM = CameraModel()
BACKWARD = DockBackwardEnv.scenario
NOISE_FREE = AnalyticPerception(CAM)  # the camera's deterministic image, no PerceptionNoise


def noise_free_in_cell(pose: tuple[float, float, float]) -> bool:
    """The noise-free state at ``pose`` (head centred on the markers) is in the goal cell."""
    pan = centred_pan(pose)
    return bool(backward_goal(backward_state(NOISE_FREE.visible(pose, pan), CAM, pan)))


def error_cm_deg(pose: tuple[float, float, float]) -> list[float]:
    dx, dy, dyaw = BACKWARD.pose_error(pose)
    return [100 * dx, 100 * dy, math.degrees(dyaw)]


def classify(end_poses: list[tuple[float, float, float]]) -> dict[str, Any]:
    """Counts and median |error| of the two classes."""
    out: dict[str, Any] = {"false_positives": len(end_poses)}
    flags = [noise_free_in_cell(p) for p in end_poses]
    for name, want in (("noise_free_in_cell", True), ("by_noise", False)):
        errs = np.abs([error_cm_deg(p) for p, f in zip(end_poses, flags, strict=True) if f == want])
        out[name] = len(errs)
        out[f"{name}_median_abs_err"] = (
            np.median(errs, axis=0).round(2).tolist() if len(errs) else []
        )
    return out


def expert_from(starts: list[list[float]], seeds: list[int], perception: str) -> dict[str, Any]:
    """The noise-free-keyed expert from the same starts (same env seeds)."""
    env = DockBackwardEnv(perception=perception)
    op = ExpertOperator(BACKWARD, OperatorNoise(0.0))
    ends, outcomes = [], []
    try:
        for start, seed in zip(starts, seeds, strict=True):
            ep = teleoperate(env, op, seed=seed, start=tuple(start), max_steps=200)  # type: ignore[arg-type]
            outcomes.append(ep.outcome)
            if ep.outcome == "false_positive":
                ends.append(ep.true_poses[-1])
    finally:
        env.close()
    out = classify(ends)
    out["episodes"] = len(outcomes)
    out["success"] = outcomes.count("success")
    return out


def one_seed(seed: int, n: int, perception: str) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix="bfp-") as tmp:
        res = reproduce_docking(
            "table2", test_trials=n, seed=seed, perception=perception, workdir=Path(tmp)
        )
        out: dict[str, Any] = {"seed": seed, "demo_outcomes": res.demos["outcomes"]}
        for arm in ARMS:
            lines = (Path(tmp) / f"eval-{arm}" / "trajectories.jsonl").read_text().splitlines()
            eps = [json.loads(line) for line in lines]
            ends = [tuple(e["true_poses"][-1]) for e in eps if e["outcome"] == "false_positive"]
            out[arm] = classify(ends)  # type: ignore[arg-type]
            out[arm]["episodes"] = len(eps)
            out[arm]["success"] = sum(e["outcome"] == "success" for e in eps)
        out["expert"] = expert_from([e["start"] for e in eps], [e["seed"] for e in eps], perception)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--test-trials", type=int, default=200)
    ap.add_argument("--perception", choices=["analytic", "rendered"], default="analytic")
    args = ap.parse_args()
    runs = [one_seed(s, args.test_trials, args.perception) for s in args.seeds]
    pooled: dict[str, Any] = {}
    for who in (*ARMS, "expert"):
        keys = ("episodes", "success", "false_positives", "noise_free_in_cell", "by_noise")
        pooled[who] = {k: sum(r[who][k] for r in runs) for k in keys}
        p = pooled[who]
        print(
            f"{who:>8}: {p['episodes']} episodes, success {p['success']}, false positives "
            f"{p['false_positives']} = noise-free state in the goal cell {p['noise_free_in_cell']}"
            f" + by noise {p['by_noise']}; median |dx, dy, dyaw| (cm, cm, deg) per seed: "
            + "; ".join(
                f"{r[who]['noise_free_in_cell_median_abs_err']} / "
                f"{r[who]['by_noise_median_abs_err']}"
                for r in runs
            )
        )
    demo: dict[str, int] = {}
    for r in runs:
        for k, v in r["demo_outcomes"].items():
            demo[k] = demo.get(k, 0) + v
    print(f"demonstration attempts (tele-operator, 10 % suboptimal keys): {demo}")
    print(json.dumps({"seeds": args.seeds, "pooled": pooled, "demo_outcomes": demo, "runs": runs}))


if __name__ == "__main__":
    main()

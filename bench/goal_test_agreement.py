"""The forward goal test near the goal, per pose: does the surrogate fire it as the camera does?

Draws true forward poses uniformly in a box of ``--box`` times the goal
tolerance around the goal pose (dx, dy, dyaw; colliding poses skipped),
perceives each ``--draws`` times per mode (rendered camera + ArUco, today's
surrogate ``new``, the pre-issue-22 surrogate ``old``; each mode's own
perception, then the env's common ``PerceptionNoise``, as
``bench/perception_poses.py`` does) and prints the rate at which the
perceived state passes the goal test (the preset's goal cell), inside and
outside the true tolerance and per violated tolerance, with the paired
difference ``new - rendered`` over the poses (mean ± 1.96 standard errors).
``--region band`` draws instead from where forward false positives end
(measured at their end poses: |dy| 2-4 cm and |dyaw| 8.5-11 deg of one sign,
the lateral-offset-with-yaw ambiguity, |dx| < 2 cm; poses inside the
tolerance skipped).
Issue 22's closed-loop run left forward Gaussian false positives at +0.033
(surrogate - camera); this separates "the goal test fires differently at a
pose" from "the loop takes the robot to different poses". Last line: one
JSON object.

    nice -n 10 .venv/bin/python bench/goal_test_agreement.py --poses 2000 --draws 12
    nice -n 10 .venv/bin/python bench/goal_test_agreement.py --region band --poses 1500
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from perception_poses import draws

from dockrl.evaluation.envs.docking.analytic import OLD_MODEL, AnalyticPerception
from dockrl.evaluation.envs.docking.aruco import RenderedPerception
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.envs import DockForwardEnv
from dockrl.evaluation.envs.docking.perception import Perception, forward_goal

MODES = ("rendered", "new", "old")
Row = dict[str, Any]


def _offset(rng: np.random.Generator, region: str, box: float) -> tuple[float, float, float]:
    """(dx, dy, dyaw) of one pose from the goal pose, drawn from ``region``."""
    sc = DockForwardEnv.scenario
    if region == "band":
        sign = float(rng.choice([-1.0, 1.0]))
        dyaw = sign * math.radians(float(rng.uniform(8.5, 11.0)))
        return float(rng.uniform(-0.02, 0.02)), sign * float(rng.uniform(0.02, 0.04)), dyaw
    dx, dy = (float(rng.uniform(-box * t, box * t)) for t in sc.tol_xy)
    return dx, dy, float(rng.uniform(-box * sc.tol_yaw, box * sc.tol_yaw))


def sample(n: int, box: float, n_draws: int, seed: int, region: str = "box") -> list[Row]:
    """``n`` poses near the goal with each mode's goal-test firing rate."""
    sc = DockForwardEnv.scenario
    cam = CameraModel()
    percs: dict[str, Perception] = {
        "rendered": RenderedPerception(cam),
        "new": AnalyticPerception(cam),
        "old": AnalyticPerception(cam, OLD_MODEL),
    }
    rng = np.random.default_rng(seed)
    gx, gy, gyaw = sc.goal_pose
    rows: list[Row] = []
    while len(rows) < n:
        dx, dy, dyaw = _offset(rng, region, box)
        pose = (gx + dx, gy + dy, gyaw + dyaw)
        if sc.collides(pose) or (region == "band" and sc.at_goal(pose)):
            continue
        row: Row = {"dx": dx, "dy": dy, "dyaw": dyaw, "inside": sc.at_goal(pose)}
        for mode, perc in percs.items():
            states = draws("forward", perc, (pose, 0.0), n_draws, rng)
            row[mode] = float(
                np.mean([bool(np.isfinite(s).all() and forward_goal(s)) for s in states])
            )
        rows.append(row)
    return rows


def groups() -> dict[str, Callable[[Row], bool]]:
    """Named pose groups by which true tolerance they violate."""
    sc = DockForwardEnv.scenario
    ty = sc.tol_xy[1]
    tw = sc.tol_yaw

    def out(r: Row) -> bool:
        return not r["inside"]

    return {
        "inside tolerance": lambda r: bool(r["inside"]),
        "outside tolerance": out,
        "outside: yaw only": lambda r: out(r) and abs(r["dyaw"]) > tw and abs(r["dy"]) <= ty,
        "outside: dy only": lambda r: out(r) and abs(r["dy"]) > ty and abs(r["dyaw"]) <= tw,
        "outside: dx only": lambda r: out(r) and abs(r["dy"]) <= ty and abs(r["dyaw"]) <= tw,
        "outside, closer (dx < 0)": lambda r: out(r) and r["dx"] < 0,
        "outside, farther (dx > 0)": lambda r: out(r) and r["dx"] > 0,
    }


def summary(rows: list[Row]) -> dict[str, Any]:
    """Per group: poses, each mode's firing rate, new - rendered with its half-width."""
    out: dict[str, Any] = {}
    for name, sel in groups().items():
        chosen = [r for r in rows if sel(r)]
        if not chosen:
            continue
        diff = np.array([r["new"] - r["rendered"] for r in chosen])
        half = 1.96 * float(diff.std()) / math.sqrt(len(diff))
        out[name] = {
            "poses": len(chosen),
            **{m: round(float(np.mean([r[m] for r in chosen])), 4) for m in MODES},
            "new_minus_rendered": [round(float(diff.mean()), 4), round(half, 4)],
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=2000)
    ap.add_argument("--draws", type=int, default=12)
    ap.add_argument("--box", type=float, default=1.6, help="box half-width in tolerances")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--region", choices=["box", "band"], default="box")
    args = ap.parse_args()
    result = summary(sample(args.poses, args.box, args.draws, args.seed, args.region))
    for name, r in result.items():
        d, h = r["new_minus_rendered"]
        rates = "  ".join(f"{m} {r[m]:.3f}" for m in MODES)
        print(f"{name:28s} {r['poses']:5d} poses  {rates}  new - rendered {d:+.3f} ± {h:.3f}")
    print(json.dumps({"protocol": vars(args), "groups": result}))


if __name__ == "__main__":
    main()

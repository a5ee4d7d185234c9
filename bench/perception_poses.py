"""Paired per-pose comparison of the two perception modes on real rollout poses.

Collects true poses (and head pans) along docking rollouts -- the expert
tele-operator with a high suboptimal-key rate and random-action walks from
the test starts, so the oblique views and the marker-lost band are visited
-- and perceives each pose with both modes, noise-free (the rendered
pipeline is deterministic; the analytic one without its corner noise and
with deterministic marginal detections) and with each mode's noise. Prints
per task and region (near the goal, mid range, far; oblique views; the
marker-lost band at the image edge) the detection rate of each small
marker, the rate of the "not detected" state, the bias and spread of each
state variable (analytic - rendered), and the goal-test hit rate at
noise-free goal poses. Last line: one JSON object.

    .venv/bin/python bench/perception_poses.py --episodes 40
"""

from __future__ import annotations

import argparse
import json
import math
from collections import defaultdict
from typing import Any

import numpy as np

from dockrl.evaluation.envs.docking.analytic import AnalyticModel, AnalyticPerception
from dockrl.evaluation.envs.docking.aruco import RenderedPerception
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.envs import DockBackwardEnv, DockForwardEnv
from dockrl.evaluation.envs.docking.perception import (
    LEFT_ID,
    RIGHT_ID,
    backward_goal,
    backward_state,
    forward_goal,
    forward_state,
    view_angle_deg,
)
from dockrl.evaluation.envs.docking.scenario import BACKWARD, FORWARD, MARKERS
from dockrl.evaluation.envs.docking.teleop import ExpertOperator, OperatorNoise

TASKS = {"forward": (DockForwardEnv, FORWARD), "backward": (DockBackwardEnv, BACKWARD)}


def rollout_poses(task: str, episodes: int, seed: int) -> list[tuple[tuple[float, float, float], float]]:
    """(pose, head pan) along expert (noisy) and random-walk rollouts."""
    cls, scenario = TASKS[task]
    env = cls(perception="analytic")
    op = ExpertOperator(scenario, OperatorNoise(0.3))
    rng = np.random.default_rng(seed)
    out = []
    for ep in range(episodes):
        _obs, info = env.reset(seed=seed * 10_000 + ep)
        walk = ep % 2 == 1
        for _ in range(60):
            pose = tuple(float(v) for v in info["true_pose"])
            out.append((pose, float(info["head_pan"])))
            a = int(rng.integers(6)) if walk else op.act(pose, rng)[0]  # type: ignore[arg-type]
            _obs, _r, term, trunc, info = env.step(a)
            if term or trunc:
                break
    env.close()
    return out


def region(task: str, pose: tuple[float, float, float], pan: float, cam: CameraModel) -> list[str]:
    dist = math.hypot(pose[0], pose[1])
    view = max(view_angle_deg(pose, m, cam) for m in MARKERS if m.marker_id in (LEFT_ID, RIGHT_ID))
    out = ["all"]
    out.append("near (<0.22 m)" if dist < 0.22 else ("mid (0.22-0.35)" if dist < 0.35 else "far (>=0.35)"))
    if view > 35:
        out.append("oblique (>35 deg)")
    # marker-lost band: a small marker's projected centre near the image's side edges
    u = [float(cam.project(m.centre[None, :], pose, pan)[0, 0]) for m in MARKERS if m.marker_id in (LEFT_ID, RIGHT_ID)]
    if any(not math.isfinite(x) or x < 0.12 * cam.width or x > 0.88 * cam.width for x in u):
        out.append("edge band (|u-c|>0.38 W)")
    return out


def state(task: str, det: dict[int, Any], cam: CameraModel, pan: float) -> np.ndarray:
    if task == "forward":
        s = forward_state(det, cam)
        return np.full(3, np.nan) if s is None else s
    return backward_state(det, cam, pan)


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tasks", nargs="+", default=["forward", "backward"])
    args = ap.parse_args()
    cam = CameraModel()
    rendered = RenderedPerception(cam)
    exact = AnalyticPerception(cam, AnalyticModel(corner_px=0.0))
    noisy = AnalyticPerception(cam)
    rng = np.random.default_rng(args.seed)
    summary: dict[str, Any] = {}
    for task in args.tasks:
        goal_ok = FORWARD.at_goal if task == "forward" else BACKWARD.at_goal
        goal_test = forward_goal if task == "forward" else backward_goal
        poses = rollout_poses(task, args.episodes, args.seed)
        acc: dict[str, dict[str, list[Any]]] = defaultdict(lambda: defaultdict(list))
        for pose, pan in poses:
            dr = rendered.detect(pose, pan, None)
            de = exact.visible(pose, pan)
            dn = noisy.detect(pose, pan, rng)
            sr, se, sn = (state(task, d, cam, pan) for d in (dr, de, dn))
            at_goal = goal_ok(pose)
            for reg in region(task, pose, pan, cam):
                a = acc[reg]
                a["n"].append(1)
                for mid in (LEFT_ID, RIGHT_ID):
                    a[f"det{mid}_r"].append(mid in dr)
                    a[f"det{mid}_a"].append(mid in de)
                a["lost_r"].append(bool(np.isnan(sr[:2]).all()))
                a["lost_a"].append(bool(np.isnan(se[:2]).all()))
                a["diff_exact"].append(se - sr)
                a["diff_noisy"].append(sn - sr)
                if at_goal:
                    a["goal_r"].append(goal_test(sr))
                    a["goal_a"].append(goal_test(se))
                    a["goal_an"].append(goal_test(sn))
        names = ("d", "phi", "alpha") if task == "forward" else ("size_left", "size_right", "head_pan")
        out: dict[str, Any] = {}
        print(f"== {task}: {len(poses)} poses")
        for reg, a in acc.items():
            row: dict[str, Any] = {"poses": len(a["n"])}
            for key in ("det1_r", "det1_a", "det2_r", "det2_a", "lost_r", "lost_a"):
                row[key] = round(float(np.mean(a[key])), 3)
            for key in ("diff_exact", "diff_noisy"):
                d = np.array(a[key])
                both = np.isfinite(d).all(axis=1) if task == "forward" else np.isfinite(d[:, :2]).all(axis=1)
                d = d[both]
                row[key] = {
                    n: [round(float(np.mean(d[:, i])), 3), round(float(np.std(d[:, i])), 3)]
                    for i, n in enumerate(names)
                    if len(d)
                }
            for key in ("goal_r", "goal_a", "goal_an"):
                row[key] = [int(np.sum(a[key])), len(a[key])]
            out[reg] = row
            print(f"-- {reg}: {row['poses']} poses")
            print(f"   detected L r/a {row['det1_r']}/{row['det1_a']}  R r/a {row['det2_r']}/{row['det2_a']}  "
                  f"not-detected state r/a {row['lost_r']}/{row['lost_a']}")
            for key in ("diff_exact", "diff_noisy"):
                cells = "  ".join(f"{n} {m:+.3f}±{s:.3f}" for n, (m, s) in row[key].items())
                print(f"   analytic{'(exact)' if key == 'diff_exact' else '(noisy)'} - rendered: {cells}")
            print(f"   goal test at true goal poses: rendered {row['goal_r']}, analytic exact {row['goal_a']}, analytic noisy {row['goal_an']}")
        summary[task] = out
    rendered.close()
    print(json.dumps(summary))


if __name__ == "__main__":
    main()

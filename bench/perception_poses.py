"""Paired per-pose comparison of the two perception modes on real rollout poses.

Collects true poses (and head pans) along docking rollouts -- the expert
tele-operator with a high suboptimal-key rate, and random-action walks from
the test starts, so that oblique views and the marker-lost band are visited
-- and perceives each pose with the rendered pipeline (camera + ArUco) and
with analytic models: ``old`` (the surrogate before issue 22: 0.5 px fresh
corner noise per frame, no size bias), ``prev`` (issue 22's first round,
``SIZE_BIAS_MODEL``: a mean size bias, random aliasing), ``r2`` (its second
round, ``ROW_SNAP_MODEL``: row snapping from the panel face) and ``new`` (the
default: row snapping from the plane the renderer draws the quads on). Every
frame then gets the env's common perception noise (``PerceptionNoise``:
corner jitter, drop-outs), ``--draws`` times per pose. Per task and region
(near the goal, mid range, start range, oblique views, the marker-lost band
at the image's side edges) it prints

* the detection rate of each small marker and the rate of the "not
  detected" state (noise-free);
* per state variable the error of each mode's own perception (rendered:
  the frame; analytic: its model, before the common noise) against the exact
  geometry: mean and spread over the poses (``error_<mode>``) -- what a
  rollout meets step by step, as consecutive poses differ;
* per state variable the bias (median per pose, model - rendered, averaged)
  and the frame-to-frame spread of each mode at a fixed pose (σ over the
  draws, RMS over the poses);
* the goal-test hit rate at poses whose true pose is docked (noisy draws).

Last line: one JSON object.

    nice -n 10 .venv/bin/python bench/perception_poses.py --episodes 30 --draws 30
"""

from __future__ import annotations

import argparse
import json
import math
from collections import defaultdict
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.evaluation.envs.docking.analytic import (
    EXACT_MODEL,
    OLD_MODEL,
    ROW_SNAP_MODEL,
    SIZE_BIAS_MODEL,
    AnalyticPerception,
)
from dockrl.evaluation.envs.docking.aruco import RenderedPerception
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.envs import DockBackwardEnv, DockForwardEnv
from dockrl.evaluation.envs.docking.perception import (
    BACKWARD_NAMES,
    FORWARD_NAMES,
    LEFT_ID,
    RIGHT_ID,
    Detections,
    Perception,
    PerceptionNoise,
    apply_noise,
    backward_goal,
    backward_state,
    forward_goal,
    forward_state,
    view_angle_deg,
)
from dockrl.evaluation.envs.docking.scenario import MARKERS
from dockrl.evaluation.envs.docking.teleop import ExpertOperator, OperatorNoise

TASKS: dict[str, Any] = {
    "forward": (DockForwardEnv, DockForwardEnv.scenario),
    "backward": (DockBackwardEnv, DockBackwardEnv.scenario),
}
#: the analytic models compared with the renderer: before issue 22, its first round, today's
MODELS = ("old", "prev", "r2", "new")
EXACT = AnalyticPerception(CameraModel(), EXACT_MODEL)
PoseRow = tuple[tuple[float, float, float], float]


def rollout_poses(task: str, episodes: int, seed: int) -> list[PoseRow]:
    """(pose, head pan) along expert (noisy) and random-walk rollouts."""
    cls, scenario = TASKS[task]
    env = cls(perception="analytic")
    op = ExpertOperator(scenario, OperatorNoise(0.3))
    rng = np.random.default_rng(seed)
    out: list[PoseRow] = []
    for ep in range(episodes):
        _obs, info = env.reset(seed=seed * 10_000 + ep)
        for _ in range(60):
            pose = tuple(float(v) for v in info["true_pose"])
            out.append((pose, float(info["head_pan"])))  # type: ignore[arg-type]
            a = int(rng.integers(6)) if ep % 2 else op.act(pose, rng)[0]  # type: ignore[arg-type]
            _obs, _r, term, trunc, info = env.step(a)
            if term or trunc:
                break
    env.close()
    return out


def regions(pose: tuple[float, float, float], pan: float, cam: CameraModel) -> list[str]:
    """The regions a pose belongs to (``all`` always)."""
    dist = math.hypot(pose[0], pose[1])
    small = [m for m in MARKERS if m.marker_id in (LEFT_ID, RIGHT_ID)]
    out = ["all", "near <0.22 m" if dist < 0.22 else "mid" if dist < 0.35 else "start >=0.35 m"]
    if max(view_angle_deg(pose, m, cam) for m in small) > 35:
        out.append("oblique >35 deg")
    us = [float(cam.project(m.centre[None, :], pose, pan)[0, 0]) for m in small]
    if any(not math.isfinite(u) or abs(u - cam.cx) > 0.38 * cam.width for u in us):
        out.append("edge band")
    return out


def state(task: str, det: Detections, cam: CameraModel, pan: float) -> NDArray[np.float64]:
    if task == "forward":
        s = forward_state(det, cam)
        return np.full(3, np.nan) if s is None else s
    return backward_state(det, cam, pan)


def draws(
    task: str, perc: Perception, pose: PoseRow, n: int, rng: np.random.Generator
) -> NDArray[np.float64]:
    """``n`` noisy states at one pose (the mode's own noise + the common noise)."""
    cam = perc.camera
    noise = PerceptionNoise()
    rows = []
    for _ in range(n):
        det = apply_noise(perc.detect(pose[0], pose[1], rng), noise, cam, rng)
        rows.append(state(task, det, cam, pose[1]))
    return np.array(rows)


def per_pose(task: str, percs: dict[str, Perception], pose: PoseRow, n: int, rng: Any) -> Any:
    """Noise-free detections and noisy draws of one pose per mode."""
    clean = {
        "rendered": percs["rendered"].detect(pose[0], pose[1], None),
        # the models' noise-free frames ("old" had no noise-free frame: its noise was the model)
        **{m: percs[m].visible(pose[0], pose[1]) for m in MODELS if m != "old"},  # type: ignore[attr-defined]
    }
    noisy = {k: draws(task, p, pose, n, rng) for k, p in percs.items()}
    cam = percs["rendered"].camera
    exact = state(task, EXACT.visible(pose[0], pose[1]), cam, pose[1])
    own = {**clean, "old": percs["old"].detect(pose[0], pose[1], rng)}
    errors = {k: state(task, d, cam, pose[1]) - exact for k, d in own.items()}
    return clean, noisy, errors


def summarise(task: str, acc: dict[str, Any]) -> dict[str, Any]:
    names = FORWARD_NAMES if task == "forward" else BACKWARD_NAMES
    row: dict[str, Any] = {"poses": len(acc["lost"]["rendered"])}
    for key in ("det_left", "det_right", "lost"):
        row[key] = {k: round(float(np.mean(v)), 3) for k, v in acc[key].items()}
    for model in MODELS:
        d = np.array(acc["bias"][model])
        row[f"bias_{model}"] = {
            n: round(float(np.nanmean(d[:, i])), 3) for i, n in enumerate(names)
        }
    for mode in ("rendered", *MODELS):
        e = np.array(acc["error"][mode])
        e = e[np.isfinite(e[:, :2]).all(axis=1)]
        row[f"error_{mode}"] = {
            n: [round(float(e[:, i].mean()), 3), round(float(e[:, i].std()), 3)]
            for i, n in enumerate(names)
            if len(e)
        }
        s = np.array(acc["spread"][mode])
        row[f"spread_{mode}"] = {
            n: round(float(np.sqrt(np.nanmean(s[:, i] ** 2))), 3) for i, n in enumerate(names)
        }
    row["goal_hits"] = {k: [int(np.sum(v)), len(v)] for k, v in acc["goal"].items()}
    return row


def run_task(task: str, args: argparse.Namespace, percs: dict[str, Perception]) -> dict[str, Any]:
    cam = percs["rendered"].camera
    goal_test = forward_goal if task == "forward" else backward_goal
    docked = TASKS[task][1].at_goal
    rng = np.random.default_rng(args.seed)
    accs: dict[str, Any] = defaultdict(lambda: defaultdict(lambda: defaultdict(list)))
    for pose in rollout_poses(task, args.episodes, args.seed):
        clean, noisy, errors = per_pose(task, percs, pose, args.draws, rng)
        med = {k: np.nanmedian(v, axis=0) for k, v in noisy.items()}
        for reg in regions(pose[0], pose[1], cam):
            a = accs[reg]
            for mode, det in clean.items():
                a["det_left"][mode].append(LEFT_ID in det)
                a["det_right"][mode].append(RIGHT_ID in det)
                a["lost"][mode].append(bool(np.isnan(state(task, det, cam, pose[1])[:2]).all()))
            for model in MODELS:
                a["bias"][model].append(med[model] - med["rendered"])
            for mode, e in errors.items():
                a["error"][mode].append(e)
            for mode, v in noisy.items():
                ok = v[np.isfinite(v[:, :2]).all(axis=1)]
                a["spread"][mode].append(ok.std(axis=0) if len(ok) > 2 else np.full(3, np.nan))
                if docked(pose[0]):
                    a["goal"][mode] += [bool(goal_test(s)) for s in v]
    return {reg: summarise(task, a) for reg, a in accs.items()}


def show(task: str, out: dict[str, Any]) -> None:
    for reg, r in out.items():
        print(f"-- {task} {reg}: {r['poses']} poses")
        print(f"   detected left {r['det_left']} right {r['det_right']}; not-detected {r['lost']}")
        for key in ("error_rendered", *(f"error_{m}" for m in MODELS)):
            cells = "  ".join(f"{n} {m:+.3f}±{sd:.3f}" for n, (m, sd) in r[key].items())
            print(f"   {key:16s} {cells}")
        keys = (*(f"bias_{m}" for m in MODELS), "spread_rendered", *(f"spread_{m}" for m in MODELS))
        for key in keys:
            print(f"   {key:16s} " + "  ".join(f"{n} {v:+.3f}" for n, v in r[key].items()))
        print(f"   goal-test hits at docked poses (noisy draws): {r['goal_hits']}")


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--draws", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tasks", nargs="+", default=["forward", "backward"], choices=sorted(TASKS))
    args = ap.parse_args()
    cam = CameraModel()
    rendered = RenderedPerception(cam)
    percs: dict[str, Perception] = {
        "rendered": rendered,
        "old": AnalyticPerception(cam, OLD_MODEL),
        "prev": AnalyticPerception(cam, SIZE_BIAS_MODEL),
        "r2": AnalyticPerception(cam, ROW_SNAP_MODEL),
        "new": AnalyticPerception(cam),
    }
    summary = {}
    for task in args.tasks:
        summary[task] = run_task(task, args, percs)
        show(task, summary[task])
    rendered.close()
    print(json.dumps(summary))


if __name__ == "__main__":
    main()

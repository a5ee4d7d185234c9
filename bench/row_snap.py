"""Check the analytic model's row snapping against the renderer, pose by pose.

The rendered pipeline (pybullet's tiny renderer, hard edges, + ArUco
sub-pixel refinement) puts every corner's *row* on a fixed inset past a
pixel-row boundary; ``AnalyticModel.row_snap`` models it. Along real rollout
poses (``perception_poses.rollout_poses``: the expert with 30 % suboptimal
keys and random walks, forward and backward) plus the fit's random views
(``fit_analytic_perception.sample_pose``), per small marker it compares the
apparent height (what d, phi and the backward sizes come from) of each model
with the renderer's, at the same pose, noise-free:

* the rendered rows' fractional positions by refinement window (the inset f);
* per model (``new`` = today's default, ``r2`` = issue 22's second round:
  a snap threshold growing with the height, corners projected from the panel
  face; ``prev`` = its first round: mean size bias + random aliasing, ``old`` =
  before issue 22): the share of
  markers whose height is within 0.1 px of the renderer's, the mean, spread
  and RMS of the height difference, the share whose four corner rows are on
  the renderer's pixel rows -- overall and by rendered height band (the
  start range's ~20 px to the contacts' 50-70 px).

Last line: one JSON object.

    nice -n 10 .venv/bin/python bench/row_snap.py --episodes 40 --random 1000
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np
from fit_analytic_perception import sample_pose
from perception_poses import rollout_poses

from dockrl.evaluation.envs.docking.analytic import (
    OLD_MODEL,
    ROW_SNAP_MODEL,
    SIZE_BIAS_MODEL,
    AnalyticModel,
    AnalyticPerception,
)
from dockrl.evaluation.envs.docking.aruco import RenderedPerception
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.perception import LEFT_ID, RIGHT_ID

MODELS = {"new": AnalyticModel(), "r2": ROW_SNAP_MODEL, "prev": SIZE_BIAS_MODEL, "old": OLD_MODEL}
#: side ranges (px) of the refinement windows 1..4 (``AnalyticPerception._snapped``)
WINDOWS = ((0.0, 30.0), (30.0, 50.0), (50.0, 70.0), (70.0, 90.0))


def heights(quad: np.ndarray) -> float:
    """Mean of the two vertical edges (px)."""
    return 0.5 * float(quad[3, 1] - quad[0, 1] + quad[2, 1] - quad[1, 1])


def collect(args: argparse.Namespace) -> list[tuple[tuple[float, float, float], float]]:
    """Rollout poses of both tasks plus random views."""
    poses = rollout_poses("forward", args.episodes, args.seed)
    poses += rollout_poses("backward", args.episodes, args.seed)
    rng = np.random.default_rng(args.seed)
    poses += [sample_pose(rng) for _ in range(args.random)]
    return poses


#: rendered height bands (px) of the per-band figures: the start range to the contacts
BANDS = ((0.0, 30.0), (30.0, 40.0), (40.0, 60.0), (60.0, 1000.0))


def summary(diffs: np.ndarray, rows_hit: np.ndarray) -> dict[str, float]:
    """Share within 0.1 px, mean, spread and RMS of height differences; rows on the pixel row."""
    return {
        "within_0.1px": round(float((np.abs(diffs) < 0.1).mean()), 3),
        "mean_px": round(float(diffs.mean()), 3),
        "sd_px": round(float(diffs.std()), 3),
        "rms_px": round(float(np.sqrt(np.mean(diffs**2))), 3),
        "rows_on_pixel_row": round(float(rows_hit.mean()), 4),
    }


def measure(poses: list[Any], cam: CameraModel) -> dict[str, Any]:
    rendered = RenderedPerception(cam)
    models = {k: AnalyticPerception(cam, m) for k, m in MODELS.items()}
    diffs: dict[str, list[float]] = {k: [] for k in MODELS}
    hits: dict[str, list[bool]] = {k: [] for k in MODELS}
    fracs: list[tuple[float, float]] = []
    rendered_h: list[float] = []
    for pose, pan in poses:
        det_r = rendered.detect(pose, pan, None)
        dets = {k: p.visible(pose, pan) for k, p in models.items()}
        for k in (LEFT_ID, RIGHT_ID):
            if k not in det_r or not all(k in d for d in dets.values()):
                continue
            q = det_r[k]
            side = 0.25 * float(sum(np.linalg.norm(q[i] - q[(i + 1) % 4]) for i in range(4)))
            fracs.extend((side, float(v % 1.0)) for v in q[:2, 1])
            rendered_h.append(heights(q))
            for name, d in dets.items():
                diffs[name].append(heights(d[k]) - heights(q))
                # the same pixel row as the renderer's corner (the insets differ < 0.5 px)
                hits[name].append(bool(np.all(np.abs(d[k][:, 1] - q[:, 1]) < 0.5)))
    rendered.close()
    out: dict[str, Any] = {"markers": len(diffs["new"])}
    arr = np.array(fracs)
    out["inset"] = {}
    for lo, hi in WINDOWS:
        sel = (arr[:, 0] >= lo) & (arr[:, 0] < hi)
        if sel.sum() >= 10:
            out["inset"][f"{lo:.0f}-{hi:.0f}px"] = round(float(np.median(arr[sel, 1])), 3)
    h = np.array(rendered_h)
    for name in MODELS:
        a, hit = np.array(diffs[name]), np.array(hits[name])
        out[name] = summary(a, hit)
        out[name]["bands"] = {}
        for lo, hi in BANDS:
            sel = (h >= lo) & (h < hi)
            if sel.sum() >= 10:
                band = summary(a[sel], hit[sel]) | {"markers": int(sel.sum())}
                out[name]["bands"][f"{lo:.0f}-{hi:.0f}px"] = band
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=40, help="rollouts per task")
    ap.add_argument("--random", type=int, default=1000, help="random views")
    ap.add_argument("--seed", type=int, default=2)
    args = ap.parse_args()
    t0 = time.perf_counter()
    cam = CameraModel()
    poses = collect(args)
    out = measure(poses, cam)
    out["poses"] = len(poses)
    out["seconds"] = round(time.perf_counter() - t0, 1)
    print(f"{out['markers']} small markers at {len(poses)} poses ({out['seconds']} s)")
    print("rendered top-row inset by window:", out["inset"])
    for name in MODELS:
        r = out[name]
        print(
            f"{name:>5}: height within 0.1 px of the renderer's {r['within_0.1px']:.1%}, "
            f"difference {r['mean_px']:+.3f} ± {r['sd_px']:.3f} px (RMS {r['rms_px']:.3f}), "
            f"all four rows on the renderer's pixel row {r['rows_on_pixel_row']:.1%}"
        )
        for band, b in r["bands"].items():
            print(
                f"       {band:>9} ({b['markers']}): within 0.1 px {b['within_0.1px']:.1%}, "
                f"{b['mean_px']:+.3f} ± {b['sd_px']:.3f} px, RMS {b['rms_px']:.3f}"
            )
    print(json.dumps(out))


if __name__ == "__main__":
    main()

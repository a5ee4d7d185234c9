"""Fit / check the analytic perception model against the rendered one.

Samples poses over both tasks' workspaces (plus closer and more oblique
views than the start distribution), renders and detects the markers, and
compares with the analytic projection: detection agreement, corner residual
σ (the analytic ``corner_px``), the apparent height below which rendered
detection fails (``min_height_px``) and the viewing angle beyond which it
fails (``max_view_deg``). Ends with one JSON line.

    .venv/bin/python bench/fit_analytic_perception.py --poses 400
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import replace

import numpy as np

from dockrl.evaluation.envs.docking.analytic import EXACT_MODEL, AnalyticModel, AnalyticPerception
from dockrl.evaluation.envs.docking.aruco import RenderedPerception
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.scenario import MARKERS


def sample_pose(rng: np.random.Generator) -> tuple[tuple[float, float, float], float]:
    """A random camera pose looking roughly at the markers, and its pan."""
    dist = rng.uniform(0.10, 0.75)
    direction = rng.uniform(-1.3, 1.3)
    x, y = dist * math.cos(direction), dist * math.sin(direction)
    yaw = direction + math.pi + rng.uniform(-0.5, 0.5)
    if rng.random() < 0.5:  # backward-style: body sideways, the head turned
        pan = rng.uniform(1.2, 2.0)
        return (x, y, yaw - pan), pan
    return (x, y, yaw), 0.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=400)
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    cam = CameraModel(args.width, args.height)
    rendered = RenderedPerception(cam)
    # the analytic model without limits: which projections does the renderer detect?
    loose = AnalyticPerception(
        cam,
        replace(EXACT_MODEL, min_side_px=0, sure_side_px=0, margin_frac=0, max_view_deg=89.9),
    )
    fitted = AnalyticPerception(cam, AnalyticModel(corner_px=0))
    rng = np.random.default_rng(args.seed)
    rows = []  # (height px, view deg, detected by render)
    resid = []
    agree = total = 0
    t0 = time.perf_counter()
    for _ in range(args.poses):
        pose, pan = sample_pose(rng)
        det_r = rendered.detect(pose, pan, None)
        det_l = loose.visible(pose, pan)
        det_f = fitted.visible(pose, pan)
        for m in MARKERS:
            if m.marker_id not in det_l:
                continue
            c = det_l[m.marker_id]
            height = 0.5 * (np.linalg.norm(c[3] - c[0]) + np.linalg.norm(c[2] - c[1]))
            ray = m.centre - cam.eye(pose)
            view = math.degrees(math.acos(-ray[0] / float(np.linalg.norm(ray))))
            rows.append((height, view, m.marker_id in det_r))
            if m.marker_id in det_r:
                resid.append(det_r[m.marker_id] - c)
            total += 1
            agree += (m.marker_id in det_r) == (m.marker_id in det_f)
    elapsed = time.perf_counter() - t0
    arr = np.array(rows)
    res = np.array(resid).reshape(-1, 2)
    missed = arr[arr[:, 2] == 0]
    found = arr[arr[:, 2] == 1]
    out = {
        "poses": args.poses,
        "size": [args.width, args.height],
        "projected_markers": int(total),
        "rendered_detected": len(found),
        "corner_bias_px": res.mean(axis=0).round(3).tolist(),
        "corner_sigma_px": float(res.std()),
        "min_detected_height_px": float(found[:, 0].min()) if len(found) else None,
        "max_detected_view_deg": float(found[:, 1].max()) if len(found) else None,
        "missed_height_px_q": np.quantile(missed[:, 0], [0.5, 0.9]).round(1).tolist()
        if len(missed)
        else [],
        "missed_view_deg_q": np.quantile(missed[:, 1], [0.1, 0.5]).round(1).tolist()
        if len(missed)
        else [],
        "fitted_model_agreement": agree / max(total, 1),
        "render_detect_fps": args.poses / elapsed,
    }
    for h0 in (6, 8, 10, 12):
        sel = arr[(arr[:, 0] >= h0) & (arr[:, 0] < h0 + 2)]
        if len(sel):
            print(f"height [{h0},{h0 + 2}) px: detected {sel[:, 2].mean():.2f} of {len(sel)}")
    for v0 in (50, 60, 65, 70, 75, 80):
        sel = arr[(arr[:, 1] >= v0) & (arr[:, 1] < v0 + 5) & (arr[:, 0] >= 12)]
        if len(sel):
            print(f"view [{v0},{v0 + 5}) deg: detected {sel[:, 2].mean():.2f} of {len(sel)}")
    rendered.close()
    print(json.dumps(out))


if __name__ == "__main__":
    main()

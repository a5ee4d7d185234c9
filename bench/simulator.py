"""Benchmark the docking simulator: rendered vs analytic perception, and raw rendering.

Measures in one run (same machine load):

* ``render_empty``: pybullet tiny-renderer frames/s of an empty scene (the floor);
* ``render_plate``: frames/s of the default docking scene (``DockWorld``);
* ``detect``: ArUco detection calls/s on those frames;
* ``env_rendered`` / ``env_analytic``: ``DockForwardEnv.step`` calls/s with
  each perception mode (random actions, auto-reset);

and prints each as a ratio to ``render_empty`` plus the analytic/rendered
speed-up. Last line: one JSON object with all figures.

    .venv/bin/python bench/simulator.py [--frames 200] [--size 320x240]
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np


def _rate(fn: object, n: int) -> float:
    t0 = time.perf_counter()
    for i in range(n):
        fn(i)  # type: ignore[operator]
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--size", default="320x240")
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.split("x"))

    import pybullet as pb

    from dockrl.evaluation.envs.docking.aruco import MarkerDetector
    from dockrl.evaluation.envs.docking.camera import CameraModel
    from dockrl.evaluation.envs.docking.envs import DockForwardEnv
    from dockrl.evaluation.envs.docking.world import DockWorld

    cam = CameraModel(w, h)
    rng = np.random.default_rng(0)
    poses = [
        (rng.uniform(0.15, 0.45), rng.uniform(-0.1, 0.1), math.pi + rng.uniform(-0.2, 0.2))
        for _ in range(args.frames)
    ]
    world = DockWorld(cam)
    empty = pb.connect(pb.DIRECT)
    proj = pb.computeProjectionMatrixFOV(cam.vfov_deg, w / h, cam.near, cam.far)

    def render_empty(i: int) -> None:
        pb.getCameraImage(
            w,
            h,
            world.view_matrix(poses[i]),
            proj,
            renderer=pb.ER_TINY_RENDERER,
            shadow=0,
            flags=pb.ER_NO_SEGMENTATION_MASK,
            physicsClientId=empty,
        )

    frames: list[np.ndarray] = []
    figures: dict[str, float] = {}
    figures["render_empty"] = _rate(render_empty, args.frames)
    figures["render_plate"] = _rate(lambda i: frames.append(world.render(poses[i])), args.frames)
    detector = MarkerDetector()
    figures["detect"] = _rate(lambda i: detector.detect(frames[i]), args.frames)

    def env_rate(mode: str, n: int) -> float:
        env = DockForwardEnv(perception=mode, render_size=(w, h))
        env.reset(seed=0)
        act = np.random.default_rng(1)

        def step(_: int) -> None:
            *_, term, trunc, _info = env.step(int(act.integers(0, 6)))
            if term or trunc:
                env.reset()

        rate = _rate(step, n)
        env.close()
        return rate

    figures["env_rendered"] = env_rate("rendered", args.frames)
    figures["env_analytic"] = env_rate("analytic", args.frames * 20)
    base = figures["render_empty"]
    for k, v in figures.items():
        print(f"{k:14s} {v:10.1f} /s   ratio to render_empty {v / base:6.2f}")
    speedup = figures["env_analytic"] / figures["env_rendered"]
    print(f"analytic / rendered env speed-up: {speedup:.1f}x")
    world.close()
    pb.disconnect(empty)
    print(
        json.dumps(
            {
                "size": [w, h],
                **{k: round(v, 1) for k, v in figures.items()},
                "analytic_speedup": round(speedup, 1),
            }
        )
    )


if __name__ == "__main__":
    main()

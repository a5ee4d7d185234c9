"""Benchmark the docking simulator: rendered vs analytic perception, and raw rendering.

Measures in one run (same machine load):

* ``render_empty``: pybullet tiny-renderer frames/s of an empty scene (the floor);
* ``render_plate``: frames/s of the default docking scene (``DockWorld``);
* ``detect``: ArUco detection calls/s on those frames;
* ``env_rendered`` / ``env_analytic``: ``DockForwardEnv.step`` calls/s with
  each perception mode (random actions, auto-reset);
* ``episodes_<task>_<mode>``: whole tele-operated episodes per second (the
  expert with 10 % suboptimal keys, the same ``--episodes`` seeds in every
  mode), rendered also with ``--workers`` processes (the executor the
  evaluation uses); per task and mode also the frames actually rendered per
  step (the rendered mode skips frames that cannot contain a marker and
  repeated poses);

and prints each as a ratio to ``render_empty`` plus the analytic/rendered
speed-up. Last line: one JSON object with all figures.

    .venv/bin/python bench/simulator.py [--frames 200] [--size 320x240] \
        [--episodes 20] [--workers 2]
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


def episode(item: tuple[str, str, int]) -> tuple[int, int, int]:
    """One expert episode: (steps, frames rendered, frames skipped)."""
    from dockrl.evaluation.envs.docking.envs import DockBackwardEnv, DockForwardEnv
    from dockrl.evaluation.envs.docking.teleop import ExpertOperator, teleoperate

    task, mode, seed = item
    cls = DockForwardEnv if task == "forward" else DockBackwardEnv
    env = cls(perception=mode)
    try:
        ep = teleoperate(env, ExpertOperator(cls.scenario), seed=seed)
        perc = env._perception
        return ep.steps, getattr(perc, "frames", 0), getattr(perc, "skipped", 0)
    finally:
        env.close()


def episode_rates(n: int, workers: int) -> dict[str, float]:
    """Episodes/s per task and mode (rendered also on ``workers`` processes)."""
    from dockrl.executors import make_executor

    out: dict[str, float] = {}
    for task in ("forward", "backward"):
        runs = [("analytic", 1), ("rendered", 1)]
        if workers > 1:
            runs.append(("rendered", workers))
        for mode, w in runs:
            items = [(task, mode, seed) for seed in range(n)]
            with make_executor("local", workers=w) as ex:
                if w > 1:
                    ex.map(episode, items[:w])  # start the pool outside the timing
                t0 = time.perf_counter()
                res = ex.map(episode, items)
                elapsed = time.perf_counter() - t0
            key = f"episodes_{task}_{mode}" + (f"_x{w}" if w > 1 else "")
            out[key] = n / elapsed
            steps = sum(r[0] for r in res)
            if mode == "rendered" and w == 1:
                out[f"frames_per_step_{task}"] = sum(r[1] for r in res) / max(steps, 1)
                out[f"skipped_per_step_{task}"] = sum(r[2] for r in res) / max(steps, 1)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--size", default="320x240")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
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
    episodes = episode_rates(args.episodes, args.workers)
    base = figures["render_empty"]
    for k, v in figures.items():
        print(f"{k:14s} {v:10.1f} /s   ratio to render_empty {v / base:6.2f}")
    for k, v in episodes.items():
        unit = "" if k.startswith(("frames", "skipped")) else " /s"
        print(f"{k:30s} {v:10.2f}{unit}")
    for task in ("forward", "backward"):
        a, r = episodes[f"episodes_{task}_analytic"], episodes[f"episodes_{task}_rendered"]
        print(f"{task} episodes: analytic / rendered {a / r:.1f}x")
    figures.update(episodes)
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

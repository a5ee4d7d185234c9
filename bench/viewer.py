"""Benchmark ``dockrl view`` against its floor, and its memory in the dataset size.

A dataset with a small AV1 camera (``--size``, default 48x64) is written
with ``--episodes`` episodes and with 4x as many (same length). Each figure
is measured in a fresh subprocess (wall time, max RSS):

* ``floor``: read every episode's numeric columns with ``DatasetReader.episode
  (i, decode_video=False)`` — what any viewer must read;
* ``view``: ``write_viewer`` of the same dataset (reads, writes index.html,
  references the videos);
* ``view_4x``: ``write_viewer`` of the 4x dataset.

Prints ``view / floor`` (time) and ``rss(view_4x) / rss(view)`` (must stay
near 1: memory follows one episode, videos are never decoded), then one JSON
line.

    .venv/bin/python bench/viewer.py [--episodes 50] [--length 200] [--size 48x64]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np


def make(root: Path, episodes: int, length: int, h: int, w: int) -> None:
    from dockrl.datasets.lerobot.info import Feature
    from dockrl.datasets.lerobot.writer import DatasetWriter

    feats = {
        "observation.state": Feature("float32", (3,), ["d", "phi", "alpha"]),
        "action": Feature("int64", (1,), ["F", "B", "L", "R", "TL", "TR"]),
        "next.reward": Feature("float32", (1,)),
        "observation.images.head": Feature("video", (h, w, 3)),
    }
    rng = np.random.default_rng(0)
    img = np.zeros((h, w, 3), np.uint8)
    with DatasetWriter(root, fps=10, features=feats) as writer:
        for e in range(episodes):
            for k in range(length):
                img[..., 0] = (3 * k + 17 * e) % 256
                writer.add_frame(
                    {
                        "observation.state": rng.normal(size=3).astype(np.float32),
                        "action": [int(rng.integers(6))],
                        "next.reward": [float(k == length - 1)],
                        "observation.images.head": img,
                    },
                    task="dock",
                )
            writer.save_episode()


def child(mode: str, root: str, out: str) -> dict[str, Any]:
    t0 = time.perf_counter()
    if mode == "floor":
        from dockrl.datasets.lerobot.reader import DatasetReader

        reader = DatasetReader(root)
        frames = sum(len(reader.episode(i, decode_video=False).frames["timestamp"])
                     for i in range(reader.num_episodes))  # fmt: skip
    else:
        from dockrl.viewer import write_viewer

        result = write_viewer(root, out)
        frames = sum(1 for _ in result.episodes)
    seconds = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"seconds": seconds, "rss_mb": rss, "count": frames}


def run(mode: str, root: Path, out: Path) -> dict[str, Any]:
    cmd = [sys.executable, __file__, "--child", mode, "--root", str(root), "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return dict(json.loads(proc.stdout.strip().splitlines()[-1]))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--length", type=int, default=200)
    ap.add_argument("--size", default="48x64")
    ap.add_argument("--child")
    ap.add_argument("--root")
    ap.add_argument("--out")
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.child, args.root, args.out)))
        return
    h, w = (int(v) for v in args.size.split("x"))
    with tempfile.TemporaryDirectory() as tmp:
        base, big = Path(tmp) / "ds", Path(tmp) / "ds4"
        make(base, args.episodes, args.length, h, w)
        make(big, 4 * args.episodes, args.length, h, w)
        res = {
            "floor": run("floor", base, Path(tmp) / "unused"),
            "view": run("view", base, Path(tmp) / "v1"),
            "view_4x": run("view", big, Path(tmp) / "v4"),
        }
        html_mb = (Path(tmp) / "v1" / "index.html").stat().st_size / 2**20
    for name, r in res.items():
        print(f"{name:8s} {r['seconds']:7.2f} s  {r['rss_mb']:7.1f} MB")
    ratios = {
        "view/floor": res["view"]["seconds"] / res["floor"]["seconds"],
        "rss_4x/rss_1x": res["view_4x"]["rss_mb"] / res["view"]["rss_mb"],
    }
    for k, v in ratios.items():
        print(f"{k:14s} {v:.2f}")
    print(f"index.html: {html_mb:.2f} MB for {args.episodes} x {args.length} frames")
    print(json.dumps({"bench": "viewer", "episodes": args.episodes, "length": args.length,
                      "results": res, "ratios": ratios, "html_mb": html_mb}))  # fmt: skip


if __name__ == "__main__":
    main()

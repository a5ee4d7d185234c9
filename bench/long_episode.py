"""One long 640x480 episode through ingest -> discretize -> augment -> train.

Writes bench/ingest.py's ROS 2 recording (640x480 rgb8 camera at 30 fps,
100 Hz state, 10 Hz action) ``--minutes`` long (default 10: 18,000 frames,
one episode; ``--cameras N``: N such cameras of the same scene, each its own
video feature ``observation.images.head``, ``.cam1``, ...), then runs
each stage in a fresh process and prints its wall time and peak RSS
(``VmHWM``):

    ingest (--workers 1)  discretize (dock-forward)  augment --noise 1.0
    augment --mirror (with --mirror)  train (300 trials)

The last line is one JSON object with every figure and the machine's load.

    .venv/bin/python bench/long_episode.py [--minutes 10] [--cameras 1] [--mirror] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent


def _vm_hwm_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return 0.0


def child(stage: str, work: Path) -> None:
    from dockrl.pipeline.stages.augment import augment_dataset
    from dockrl.pipeline.stages.discretize import discretize_dataset
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest
    from dockrl.pipeline.stages.train import TrainConfig, train_policy

    t0 = time.perf_counter()
    if stage == "ingest":
        ingest([work / "long.mcap"], work / "map.toml", work / "raw", IngestOptions(workers=1))
    elif stage == "discretize":
        discretize_dataset(work / "raw", work / "disc", "dock-forward", coverage=False)
    elif stage == "augment-noise":
        augment_dataset(work / "disc", work / "aug-noise", noise=1.0)
    elif stage == "augment-mirror":
        augment_dataset(work / "disc", work / "aug-mirror", mirror=True)
    elif stage == "train":
        train_policy(work / "aug-noise", work / "policy", TrainConfig(trials=300, seed=0))
    seconds = time.perf_counter() - t0
    print(json.dumps({"seconds": seconds, "peak_rss_mb": _vm_hwm_mb()}))


def run(stage: str, work: Path) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": str(HERE.parent)}
    proc = subprocess.run(
        [sys.executable, __file__, "--child", stage, str(work)],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    if proc.returncode != 0:
        raise SystemExit(f"{stage} failed:\n{proc.stderr[-3000:]}")
    result: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--cameras", type=int, default=1, help="Cameras of the same scene (30 fps).")
    ap.add_argument("--mirror", action="store_true", help="Also augment --mirror (re-encodes).")
    ap.add_argument("--keep", type=Path, default=None, help="Work here and keep the outputs.")
    ap.add_argument("--child", nargs=2, metavar=("STAGE", "WORK"))
    args = ap.parse_args()
    if args.child:
        child(args.child[0], Path(args.child[1]))
        return
    sys.path.insert(0, str(HERE))
    from ingest import make_recording, topic_map_text  # bench/ingest.py

    work = args.keep or Path(tempfile.mkdtemp(prefix="dockrl-long-"))
    work.mkdir(parents=True, exist_ok=True)
    out: dict[str, Any] = {"minutes": args.minutes, "cameras": args.cameras}
    out["load_avg_1m_start"] = os.getloadavg()[0]
    try:
        t0 = time.perf_counter()
        (work / "map.toml").write_text(topic_map_text(args.cameras))
        out["frames"] = make_recording(work / "long.mcap", args.minutes * 60, args.cameras)
        out["mcap_gb"] = round((work / "long.mcap").stat().st_size / 1e9, 2)
        print(f"recording: {out['frames']} frames x {args.cameras} camera(s), "
              f"{out['mcap_gb']} GB, written in {time.perf_counter() - t0:.0f} s")  # fmt: skip
        stages = ["ingest", "discretize", "augment-noise"]
        stages += ["augment-mirror"] if args.mirror else []
        stages += ["train"]
        for stage in stages:
            got = run(stage, work)
            out[stage] = {k: round(v, 2) for k, v in got.items()}
            print(f"{stage:15s} {got['seconds']:8.1f} s  peak RSS {got['peak_rss_mb']:6.0f} MB",
                  flush=True)  # fmt: skip
        out["load_avg_1m_end"] = os.getloadavg()[0]
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()

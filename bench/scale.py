"""Scale-out benchmark: ingest of many recordings and many evaluation episodes
with 1 and 2 workers, on the local process pool and on Ray (not a test).

    python bench/scale.py [--recordings 32] [--episodes 1000] [--no-ray]

Prints wall times and speed-up ratios (2 workers / 1 worker, each against its
own 1-worker baseline measured in the same run), checks that every executor
and worker count gives identical results, and ends with one JSON line.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any


def _dataset_digest(root: Path) -> str:
    """Hash of the data parquet contents (row values), independent of file mtimes."""
    import pyarrow.parquet as pq

    h = hashlib.sha256()
    for p in sorted((root / "data").rglob("*.parquet")):
        t = pq.read_table(p)
        for col in sorted(t.column_names):
            h.update(col.encode())
            h.update(repr(t.column(col).to_pylist()).encode())
    return h.hexdigest()[:16]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recordings", type=int, default=32)
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--no-ray", action="store_true", help="Skip the Ray executor.")
    ap.add_argument(
        "--perception",
        default="rendered",
        choices=["rendered", "analytic"],
        help="Recordings with camera images (rendered: real decode work) or state only.",
    )
    args = ap.parse_args(argv)

    from dockrl.pipeline.stages.discretize import discretize_dataset
    from dockrl.pipeline.stages.evaluate import evaluate
    from dockrl.pipeline.stages.ingest import ingest
    from dockrl.pipeline.stages.teleop import record_demonstrations
    from dockrl.pipeline.stages.train import TrainConfig, train_policy

    executors = ["local"] if args.no_ray else ["local", "ray"]
    work = Path(tempfile.mkdtemp(prefix="dockrl-scale-"))
    out: dict[str, Any] = {"recordings": args.recordings, "episodes": args.episodes}
    try:
        rec = work / "recordings"
        t0 = time.perf_counter()
        record_demonstrations(
            "dock-forward",
            args.recordings,
            rec,
            seed=0,
            until_kept=True,
            perception=args.perception,
        )
        print(f"recorded {args.recordings} MCAP files in {time.perf_counter() - t0:.1f} s")
        tmap = rec / "topic_map.toml"

        if "ray" in executors:
            # one local Ray instance for all Ray runs; its start-up is reported apart
            import ray

            t0 = time.perf_counter()
            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
            out["ray_startup_s"] = round(time.perf_counter() - t0, 3)
            print(f"ray start-up               {out['ray_startup_s']:8.2f} s (not in the runs)")

        digests: dict[str, str] = {}
        for ex in executors:
            for workers in (1, 2):
                name = f"ingest_{ex}_{workers}"
                dest = work / name
                t0 = time.perf_counter()
                ingest([rec], tmap, dest, workers=workers, executor=ex)
                out[f"{name}_s"] = round(time.perf_counter() - t0, 3)
                digests[name] = _dataset_digest(dest)
                print(f"{name:22s} {out[f'{name}_s']:8.2f} s")
            out[f"ingest_{ex}_speedup"] = round(
                out[f"ingest_{ex}_1_s"] / out[f"ingest_{ex}_2_s"], 3
            )
        out["ingest_identical"] = len(set(digests.values())) == 1

        disc = discretize_dataset(
            work / "ingest_local_1", work / "disc", "dock-forward", coverage=False
        ).output
        policy = train_policy(disc, work / "policy", TrainConfig(trials=100, seed=0)).out

        results: dict[str, list[tuple[Any, ...]]] = {}
        for ex in executors:
            for workers in (1, 2):
                name = f"evaluate_{ex}_{workers}"
                t0 = time.perf_counter()
                res = evaluate(
                    policy, "dock-forward", args.episodes, seed=0, workers=workers, executor=ex
                )
                out[f"{name}_s"] = round(time.perf_counter() - t0, 3)
                out[f"{name}_episodes_per_s"] = round(args.episodes / out[f"{name}_s"], 1)
                results[name] = [(e.outcome, e.steps) for e in res.result.episodes]
                print(
                    f"{name:22s} {out[f'{name}_s']:8.2f} s  "
                    f"{out[f'{name}_episodes_per_s']:8.1f} episodes/s"
                )
            out[f"evaluate_{ex}_speedup"] = round(
                out[f"evaluate_{ex}_1_s"] / out[f"evaluate_{ex}_2_s"], 3
            )
        first = next(iter(results.values()))
        out["evaluate_identical"] = all(r == first for r in results.values())
        for ex in executors:
            print(
                f"speed-up 2 vs 1 workers ({ex}): ingest x{out[f'ingest_{ex}_speedup']}, "
                f"evaluate x{out[f'evaluate_{ex}_speedup']}"
            )
        print(
            f"identical results: ingest {out['ingest_identical']}, "
            f"evaluate {out['evaluate_identical']}"
        )
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Scale-out benchmark: ingest of many recordings and many evaluation episodes
with 1 and 2 workers, on the local process pool and on Ray (not a test).

    python bench/scale.py [--recordings 16] [--seconds 4] [--repeat 2] [--episodes 1000]
                          [--no-ray] [--no-evaluate]

Ingest: ``--recordings`` MCAP files of a 640x480 camera at 30 fps (``--seconds``
each, bench/ingest.py's synthetic scene, AV1), ``dockrl ingest --workers 1`` vs
``--workers 2`` with ``--encoder-threads 1`` (so one worker cannot use both
cores through its encoder), alternated, best of ``--repeat``, per executor;
the datasets must be byte-identical (asserted). Evaluate: ``--episodes``
episodes with 1 and 2 workers. Prints wall times and speed-ups (2 workers vs
its own 1-worker run, same run) and ends with one JSON line
(``ingest_speedup_2_workers``: {executor: ratio}).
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


def _tree_digest(root: Path) -> str:
    """Hash of every file's bytes under ``root`` (relative paths included)."""
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(root)).encode())
            h.update(hashlib.sha256(p.read_bytes()).digest())
    return h.hexdigest()[:16]


def _topic_map(path: Path) -> Path:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from ingest import TOPIC_MAP  # bench/ingest.py

    path.write_text(TOPIC_MAP)
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recordings", type=int, default=16)
    ap.add_argument("--seconds", type=float, default=4.0, help="Length of each recording.")
    ap.add_argument("--repeat", type=int, default=2, help="Ingest runs per setting (best).")
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--no-ray", action="store_true", help="Skip the Ray executor.")
    ap.add_argument("--no-evaluate", action="store_true", help="Ingest only.")
    args = ap.parse_args(argv)

    import os

    from dockrl.pipeline.stages.discretize import discretize_dataset
    from dockrl.pipeline.stages.evaluate import EvaluateOptions, evaluate
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest
    from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations
    from dockrl.pipeline.stages.train import TrainConfig, train_policy

    executors = ["local"] if args.no_ray else ["local", "ray"]
    work = Path(tempfile.mkdtemp(prefix="dockrl-scale-"))
    out: dict[str, Any] = {
        "recordings": args.recordings,
        "seconds_each": args.seconds,
        "episodes": args.episodes,
        "load_avg_1m_start": round(os.getloadavg()[0], 2),
    }
    try:
        from ingest import make_recording  # bench/ingest.py (on the path via _topic_map)

        rec = work / "recordings"
        rec.mkdir()
        tmap = _topic_map(work / "map.toml")
        t0 = time.perf_counter()
        frames = sum(
            make_recording(rec / f"rec-{i:03d}.mcap", args.seconds) for i in range(args.recordings)
        )
        out["frames"] = frames
        print(
            f"wrote {args.recordings} MCAP files ({frames} frames)"
            f" in {time.perf_counter() - t0:.1f} s"
        )

        if "ray" in executors:
            # one local Ray instance for all Ray runs; its start-up is reported apart
            import ray

            t0 = time.perf_counter()
            ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
            warm = _warm_ray_workers(2)
            out["ray_startup_s"] = round(time.perf_counter() - t0, 3)
            print(f"ray start-up               {out['ray_startup_s']:8.2f} s (not in the runs:"
                  f" the cluster and {warm} worker processes with dockrl imported)")  # fmt: skip

        digests: dict[str, str] = {}
        speedups: dict[str, float] = {}
        for ex in executors:
            best = {1: float("inf"), 2: float("inf")}
            for rep in range(args.repeat):
                for workers in (1, 2):  # alternated
                    name = f"ingest_{ex}_{workers}"
                    dest = work / f"{name}-{rep}"
                    c0, t0 = os.times(), time.perf_counter()
                    ingest(
                        [rec],
                        tmap,
                        dest,
                        IngestOptions(workers=workers, executor=ex, encoder_threads=1),
                    )
                    wall = time.perf_counter() - t0
                    if workers == 1 and ex == "local":  # in this process: its CPU is ours
                        c1 = os.times()
                        cpu = (c1.user - c0.user) + (c1.system - c0.system)
                        out["ingest_local_1_cores_busy"] = round(cpu / wall, 2)
                    best[workers] = min(best[workers], wall)
                    digests[f"{name}-{rep}"] = _tree_digest(dest)
                    shutil.rmtree(dest)
            for workers in (1, 2):
                out[f"ingest_{ex}_{workers}_s"] = round(best[workers], 3)
                print(
                    f"ingest {ex:5s} {workers} worker(s) {best[workers]:8.2f} s"
                    f" (best of {args.repeat})"
                )
            speedups[ex] = round(best[1] / best[2], 3)
        out["ingest_identical"] = len(set(digests.values())) == 1
        if not out["ingest_identical"]:
            raise SystemExit(f"ingest outputs differ: {digests}")
        out["ingest_speedup_2_workers"] = speedups
        busy = out.get("ingest_local_1_cores_busy")
        if busy:  # a reader thread + an encoder thread: one worker already overlaps work
            out["ingest_speedup_bound"] = round(2 / busy, 3)
            print(f"one worker keeps {busy} cores busy (reader, writer and encoder threads):"
                  f" on 2 idle cores 2 workers can gain at most x{2 / busy:.2f}")  # fmt: skip
        bound = f", bound x{out['ingest_speedup_bound']}" if busy else ""
        for ex, ratio in speedups.items():
            print(
                f"ingest speed-up 2 vs 1 workers ({ex}): x{ratio}{bound} (goal >= 1.7 on 2 cores)"
            )
        print("ingest datasets byte-identical for every executor and worker count")
        out["load_avg_1m_after_ingest"] = round(os.getloadavg()[0], 2)
        if args.no_evaluate:
            return _finish(out, work)

        demos = work / "demos"
        record_demonstrations(
            "dock-forward", demos, TeleopOptions(n_episodes=8, seed=0, until_kept=True)
        )
        demo_ds = ingest(
            [demos], demos / "topic_map.toml", work / "demo-ds", IngestOptions(workers=0)
        ).output
        disc = discretize_dataset(demo_ds, work / "disc", "dock-forward", coverage=False).output
        policy = train_policy(disc, work / "policy", TrainConfig(trials=100, seed=0)).output

        results: dict[str, list[tuple[Any, ...]]] = {}
        for ex in executors:
            for workers in (1, 2):
                name = f"evaluate_{ex}_{workers}"
                t0 = time.perf_counter()
                res = evaluate(
                    policy,
                    "dock-forward",
                    EvaluateOptions(episodes=args.episodes, seed=0, workers=workers, executor=ex),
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
            print(f"evaluate speed-up 2 vs 1 workers ({ex}): x{out[f'evaluate_{ex}_speedup']}")
        print(f"identical evaluation results: {out['evaluate_identical']}")
        return _finish(out, work)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise


def _warm_ray_workers(n: int) -> int:
    """Start ``n`` Ray worker processes with ingest's modules imported, before any timing
    (a cold worker would otherwise charge its start-up to the first Ray run)."""
    import ray

    @ray.remote
    def warm() -> int:
        import os

        import av  # noqa: F401

        import dockrl.pipeline.stages.ingest
        import dockrl.pipeline.stages.ingest_shards  # noqa: F401

        time.sleep(1.0)  # held long enough that the tasks land on n processes
        return os.getpid()

    return len(set(ray.get([warm.remote() for _ in range(n)])))


def _finish(out: dict[str, Any], work: Path) -> int:
    shutil.rmtree(work, ignore_errors=True)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())

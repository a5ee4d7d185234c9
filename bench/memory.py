"""Benchmark: peak memory of every dataset-reading stage is flat in episode length.

Writes two datasets of one forward-docking episode with a 640x480 camera
(AV1, as ingest writes it): a 1x one (``--frames``, default 150) and a 4x
longer one, both discretized with ``dock-forward``. Then each stage runs in
a fresh process on the 1x and on the 4x dataset and reports its peak RSS
(``VmHWM`` of the process; its children's ``ru_maxrss`` if larger):

    discretize  augment-noise  augment-mirror  coverage  train  evaluate
    hub-diff  refine

``evaluate`` evaluates the policy trained on the dataset (20 episodes); the
``refine`` stage runs one iteration (one simulated demonstration, camera
rendered, then ingest, discretize, merge into the dataset, train, evaluate).
Printed per stage: peak RSS 1x / 4x and their ratio (goal <= 1.2).

Time: ``discretize`` and ``augment --noise`` on a dataset of ``--table-frames``
frames (40 episodes, numeric columns only: with a camera the stages only
link its files) against a plain ``pyarrow.parquet.read_table`` of its data files,
each in a fresh process, alternated, best of ``--repeat``; printed as
ratios (goal <= 3). The last line is one JSON object with every figure.

    .venv/bin/python bench/memory.py [--frames 150] [--table-frames 200000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from dockrl.datasets.lerobot.info import Feature

H, W, FPS = 480, 640, 10
STAGES = (
    "discretize",
    "augment-noise",
    "augment-mirror",
    "coverage",
    "train",
    "evaluate",
    "hub-diff",
    "refine",
)


def frame(k: int, h: int = H, w: int = W) -> np.ndarray:
    """A moving synthetic scene (gradients and a travelling square)."""
    y = np.arange(h, dtype=np.uint16)[:, None]
    x = np.arange(w, dtype=np.uint16)[None, :]
    img = np.empty((h, w, 3), dtype=np.uint8)
    img[..., 0] = ((x + 4 * k) % 256).astype(np.uint8)
    img[..., 1] = ((y + 2 * k) % 256).astype(np.uint8)
    img[..., 2] = ((x // 8 + y // 8 + k) % 256).astype(np.uint8)
    c = (8 * k) % (w - 64)
    img[h // 3 : h // 3 + 64, c : c + 64] = 255
    return img


def states(n: int, e: int = 0) -> np.ndarray:
    """A forward approach inside the dock-forward ranges (d, phi, alpha)."""
    t = np.linspace(0.0, 1.0, n)
    return np.stack(
        [44.0 - 28.0 * t, 6.0 * np.sin(7 * t + e), 0.3 * np.cos(5 * t + e)], axis=-1
    ).astype(np.float32)


def write_raw(
    root: Path, lengths: list[int], *, camera: bool = True, template: Path | None = None
) -> Path:
    """Episodes of the given lengths (state, named docking actions, reward, camera).

    With ``template`` (a dataset ingested from simulated tele-operation) the
    features, fps and sidecar are the template's, so ``dockrl refine`` can
    ingest and merge new demonstrations into it.
    """
    from dockrl.datasets.lerobot.info import DEFAULT_FEATURE_NAMES, Feature
    from dockrl.datasets.lerobot.reader import DatasetReader
    from dockrl.datasets.lerobot.writer import DatasetWriter

    feats = {
        "observation.state": Feature("float32", (3,), ["d", "phi", "alpha"]),
        "action": Feature("int64", (1,), ["F", "B", "L", "R", "TL", "TR"]),
        "next.reward": Feature("float32", (1,)),
        "next.done": Feature("bool", (1,)),
    }
    fps, meta = FPS, {}
    if camera:
        feats["observation.images.head"] = Feature("video", (H, W, 3))
    if template is not None:
        ref = DatasetReader(template)
        feats = {k: f for k, f in ref.info.features.items() if k not in DEFAULT_FEATURE_NAMES}
        fps, meta = ref.info.fps, {k: v for k, v in ref.metadata.items() if k != "episodes"}
    cams = [k for k, f in feats.items() if f.is_visual]
    with DatasetWriter(root, fps=fps, features=feats) as writer:
        for key, value in meta.items():
            writer.set_metadata(key, value)
        for e, n in enumerate(lengths):
            cols = columns(feats, meta, n, e)
            visual = {
                k: (frame(i, feats[k].shape[0], feats[k].shape[1]) for i in range(n)) for k in cams
            }
            writer.add_episode(cols, ["dock forward"] * n, visual=visual)
    return root


def columns(feats: dict[str, Feature], meta: dict[str, Any], n: int, e: int) -> dict[str, Any]:
    """Episode ``e``'s numeric columns (``n`` frames) for ``feats``.

    The labels cycle through the six docking actions. A layout-3 template (an
    ``action_index`` feature) gets the labels there, each label's command from
    the sidecar's ``action_commands`` in ``action``, every state component
    present and, without a camera, the state again as the environment state;
    otherwise the label is the ``action`` itself.
    """
    from dockrl.datasets.lerobot.layout import (
        ACTION,
        ACTION_INDEX,
        ENV_STATE,
        STATE,
        STATE_PRESENT,
        command_table,
        commands_of,
    )

    last = np.arange(n) == n - 1
    labels = (np.arange(n) * 7 + e) % 6
    cols: dict[str, Any] = {
        STATE: states(n, e),
        "next.reward": last.astype(np.float32),
        "next.done": last,
        "next.success": last,
    }
    if ACTION_INDEX in feats:
        table = command_table(meta.get("action_commands"), feats[ACTION_INDEX].names or [])
        if table is None:
            raise SystemExit("template: meta/dockrl.json has no action_commands for its labels")
        cols[ACTION_INDEX] = labels
        cols[ACTION] = commands_of(labels, table)
    else:
        cols[ACTION] = labels
    if STATE_PRESENT in feats:
        cols[STATE_PRESENT] = np.ones((n, feats[STATE].shape[0]), dtype=np.float32)
    if ENV_STATE in feats:
        cols[ENV_STATE] = cols[STATE]
    return cols


# --- child: one stage in a fresh process ------------------------------------------------
def stage_call(stage: str, data: Path, out: Path) -> Callable[[], Any]:
    """``stage`` on the datasets under ``data`` (raw, disc, policy) into ``out``.

    Imports happen here, outside the timed call.
    """
    raw, disc = data / "raw", data / "disc"
    if stage == "discretize":
        from dockrl.pipeline.stages.discretize import discretize_dataset

        return lambda: discretize_dataset(raw, out, "dock-forward", coverage=False)
    if stage in ("augment-noise", "augment-mirror"):
        from dockrl.pipeline.stages.augment import augment_dataset

        if stage == "augment-noise":
            return lambda: augment_dataset(disc, out, noise=1.0)
        return lambda: augment_dataset(disc, out, mirror=True)
    if stage == "coverage":
        from dockrl.pipeline.stages.coverage import coverage_report

        return lambda: coverage_report(disc, out)
    if stage == "train":
        from dockrl.pipeline.stages.train import TrainConfig, train_policy

        return lambda: train_policy(disc, out, TrainConfig(trials=30, seed=0))
    if stage == "evaluate":
        from dockrl.pipeline.stages.evaluate import EvaluateOptions, evaluate

        return lambda: evaluate(
            data / "policy", "dock-forward", EvaluateOptions(episodes=20, seed=0, out_dir=out)
        )
    if stage == "hub-diff":
        from dockrl.datasets.hub.store import Hub

        def hub_diff() -> None:
            hub = Hub(out / "hub")
            a = hub.commit("bench/mem", raw, message="raw")
            b = hub.commit("bench/mem", disc, message="disc")
            hub.diff(a.spec, b.spec)

        return hub_diff
    if stage == "refine":
        from dockrl.pipeline.refine.docking_run import run_refine
        from dockrl.pipeline.refine.loop import RefineConfig
        from dockrl.pipeline.refine.options import RefineOptions

        config = RefineConfig(
            iterations=1, demos_per_iteration=1, eval_episodes=4, arms=("takeover",), seed=0
        )
        options = RefineOptions(repo="bench/mem", trials=20, perception="rendered")
        return lambda: run_refine(
            data / "refine-disc", out / "run", config, options, hub=out / "hub"
        )
    if stage == "read-parquet":
        import pyarrow.parquet as pq

        files = sorted((raw / "data").glob("chunk-*/file-*.parquet"))
        return lambda: [pq.read_table(f) for f in files]
    raise SystemExit(f"unknown stage {stage}")


def child(stage: str, data: str, out: str) -> None:
    call = stage_call(stage, Path(data), Path(out))
    t0 = time.perf_counter()
    call()
    seconds = time.perf_counter() - t0
    print(json.dumps({"seconds": seconds, "peak_rss_mb": peak_rss_kb() / 1024}))


def peak_rss_kb() -> int:
    """This process's peak RSS (``VmHWM``), and its children's if larger.

    Not ``getrusage(RUSAGE_SELF)``: Linux carries the parent's RSS at fork
    into a child's ``ru_maxrss`` across ``exec``, which would hide the child's
    own figure below the parent's.
    """
    own = 0
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            own = int(line.split()[1])
    return max(own, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)


def measure(stage: str, data: Path, out: Path) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)}
    proc = subprocess.run(
        [sys.executable, __file__, "--child", stage, str(data), str(out)],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    if proc.returncode != 0:
        raise SystemExit(f"{stage} on {data} failed:\n{proc.stderr[-3000:]}")
    result: dict[str, float] = json.loads(proc.stdout.strip().splitlines()[-1])
    return result


def refine_template(root: Path) -> Path:
    """One simulated demonstration (camera rendered), ingested: the refine base's format."""
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest
    from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations

    rec = root / "recordings"
    record_demonstrations(
        "dock-forward", rec, TeleopOptions(n_episodes=1, perception="rendered", seed=0)
    )
    return ingest([rec], rec / "topic_map.toml", root / "ingested", IngestOptions(workers=0)).output


def prepare(
    root: Path, lengths: list[int], *, camera: bool = True, template: Path | None = None
) -> Path:
    from dockrl.pipeline.stages.discretize import discretize_dataset
    from dockrl.pipeline.stages.train import TrainConfig, train_policy

    write_raw(root / "raw", lengths, camera=camera)
    discretize_dataset(root / "raw", root / "disc", "dock-forward", coverage=False)
    train_policy(root / "disc", root / "policy", TrainConfig(trials=30, seed=0))
    if template is not None:
        write_raw(root / "refine-raw", lengths, template=template)
        discretize_dataset(
            root / "refine-raw", root / "refine-disc", "dock-forward", coverage=False
        )
    return root


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--table-frames", type=int, default=200_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--stages", default=",".join(STAGES))
    parser.add_argument("--child", nargs=3, metavar=("STAGE", "DATA", "OUT"))
    args = parser.parse_args()
    if args.child:
        child(*args.child)
        return
    stages = [s for s in args.stages.split(",") if s]
    figures: dict[str, Any] = {"frames_1x": args.frames, "frames_4x": 4 * args.frames}
    with tempfile.TemporaryDirectory(prefix="dockrl-bench-memory-") as tmp:
        base = Path(tmp)
        t0 = time.perf_counter()
        template = refine_template(base / "template") if "refine" in stages else None
        data = {m: prepare(base / f"x{m}", [m * args.frames], template=template) for m in (1, 4)}
        print(f"datasets written in {time.perf_counter() - t0:.1f} s")
        print(f"{'stage':16s} {'1x MB':>8s} {'4x MB':>8s} {'ratio':>6s}  (goal <= 1.2)")
        rss: dict[str, dict[str, float]] = {}
        for stage in stages:
            one = measure(stage, data[1], base / f"out-{stage}-1")
            four = measure(stage, data[4], base / f"out-{stage}-4")
            ratio = four["peak_rss_mb"] / one["peak_rss_mb"]
            rss[stage] = {"1x": one["peak_rss_mb"], "4x": four["peak_rss_mb"], "ratio": ratio}
            print(f"{stage:16s} {one['peak_rss_mb']:8.0f} {four['peak_rss_mb']:8.0f} {ratio:6.2f}")
        figures["peak_rss"] = rss
        # time against a plain parquet read of the same table
        n_eps = 40
        per = max(1, args.table_frames // n_eps)
        table = prepare(base / "table", [per] * n_eps, camera=False)
        best: dict[str, float] = {}
        for _ in range(args.repeat):
            for stage in ("read-parquet", "discretize", "augment-noise"):
                got = measure(stage, table, base / f"t-{stage}-{time.monotonic_ns()}")
                best[stage] = min(best.get(stage, float("inf")), got["seconds"])
        base_s = best["read-parquet"]
        figures["table_frames"] = per * n_eps
        figures["seconds"] = best
        for stage in ("discretize", "augment-noise"):
            figures[f"{stage}_vs_parquet_read"] = best[stage] / base_s
            print(
                f"{stage} {best[stage]:.3f} s = {best[stage] / base_s:.1f} x a plain parquet read"
                f" ({base_s:.3f} s, {per * n_eps} frames; goal <= 3)"
            )
    figures["load_avg_1m"] = os.getloadavg()[0]
    print(json.dumps(figures))


if __name__ == "__main__":
    main()

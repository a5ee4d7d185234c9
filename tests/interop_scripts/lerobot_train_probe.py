"""Trainer probe run under the lerobot 0.4.4 venv's python (not imported by pytest).

    python lerobot_train_probe.py JOBS.json RESULTS.json

JOBS.json is a list of jobs, run in this one process (torch and lerobot are
imported once):

- ``{"kind": "train", "name": N, "argv": [...]}`` — ``lerobot-train``'s own
  entry point (``lerobot.scripts.lerobot_train.main``) with ``argv`` as its
  command line; the result records every step's printed training line
  (``log_freq = 1``) and its loss, or the exception.
- ``{"kind": "viz", "name": N, "root": R, "episode": E, "out": DIR}`` —
  ``lerobot-dataset-viz --save 1`` (writes ``DIR/*.rrd``).
- ``{"kind": "aggregate", "name": N, "roots": [...], "out": R}`` —
  ``aggregate_datasets`` of dockrl datasets into ``R``, then every frame of the
  result read back with ``LeRobotDataset``.

RESULTS.json: one object per job, ``{"name", "ok", "error", ...}``.
"""

from __future__ import annotations

import json
import math
import sys
import traceback
from pathlib import Path
from typing import Any

import torch

# torchvision 0.28 registers kernels for ops that the CPU torch 2.13 build does
# not define; define their schemas first or `import torchvision` fails.
_tv_lib = torch.library.Library("torchvision", "DEF")
_tv_lib.define("nms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
_tv_lib.define("qnms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")

import lerobot.scripts.lerobot_train as lerobot_train  # noqa: E402

_steps: list[dict[str, Any]] = []
_update_policy = lerobot_train.update_policy


def _recording_update_policy(train_tracker: Any, *args: Any, **kwargs: Any) -> Any:
    tracker, output = _update_policy(train_tracker, *args, **kwargs)
    _steps.append({"loss": float(tracker.loss.val), "line": str(tracker)})
    return tracker, output


lerobot_train.update_policy = _recording_update_policy


def run_train(job: dict[str, Any]) -> dict[str, Any]:
    _steps.clear()
    sys.argv = ["lerobot-train", *job["argv"]]
    lerobot_train.main()
    losses = [s["loss"] for s in _steps]
    return {"steps": list(_steps), "finite": bool(losses) and all(map(math.isfinite, losses))}


def run_viz(job: dict[str, Any]) -> dict[str, Any]:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.scripts.lerobot_dataset_viz import visualize_dataset

    ds = LeRobotDataset("dockrl/viz", root=job["root"])
    out = Path(job["out"])
    visualize_dataset(
        ds,
        episode_index=job["episode"],
        batch_size=4,
        num_workers=0,
        mode="local",
        save=True,
        output_dir=out,
    )
    return {"rrd": sorted(str(p) for p in out.glob("*.rrd"))}


def run_aggregate(job: dict[str, Any]) -> dict[str, Any]:
    from lerobot.datasets.aggregate import aggregate_datasets
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    roots = [Path(r) for r in job["roots"]]
    ids = [f"dockrl/part{i}" for i in range(len(roots))]
    aggregate_datasets(ids, "dockrl/aggregated", roots=roots, aggr_root=Path(job["out"]))
    ds = LeRobotDataset("dockrl/aggregated", root=job["out"])
    actions = []
    for i in range(len(ds)):
        item = ds[i]
        actions.append(item["action"].tolist())
    return {"frames": len(ds), "episodes": ds.num_episodes, "actions": actions}


RUNNERS = {"train": run_train, "viz": run_viz, "aggregate": run_aggregate}


def main() -> None:
    jobs_file, results_file = Path(sys.argv[1]), Path(sys.argv[2])  # jobs rewrite sys.argv
    jobs = json.loads(jobs_file.read_text())
    results = []
    for job in jobs:
        out: dict[str, Any] = {"name": job["name"], "kind": job["kind"], "ok": False, "error": None}
        try:
            out.update(RUNNERS[job["kind"]](job))
            out["ok"] = True
        except BaseException as err:  # SystemExit from argument parsing too
            out["error"] = f"{type(err).__name__}: {err}\n{traceback.format_exc()[-3000:]}"
        results.append(out)
        results_file.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()

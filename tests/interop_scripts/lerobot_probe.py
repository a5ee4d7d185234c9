"""Probe run under the lerobot 0.4.4 venv's python (not imported by pytest).

    python lerobot_probe.py load ROOT OUT_DIR
        Load ROOT with ``LeRobotDataset`` and dump every frame to
        OUT_DIR/frames.npz (+ OUT_DIR/meta.json: tasks per frame, totals).
    python lerobot_probe.py create ROOT MODE OUT_DIR
        Write a dataset with lerobot's own create/add_frame/save_episode/
        finalize (MODE: video | image) and dump the frames it added to
        OUT_DIR/expected.npz (+ expected.json with the tasks).

    python lerobot_probe.py batch JOBS.json
        Run several of the above in one process (JOBS.json: a list of argv
        lists), so torch and lerobot are imported once.

Exchange is by files so the dockrl test (in the dockrl venv) can compare.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch

# torchvision 0.28 registers kernels for ops that the CPU torch 2.13 build does
# not define; define their schemas first or `import torchvision` fails.
_tv_lib = torch.library.Library("torchvision", "DEF")
_tv_lib.define("nms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
_tv_lib.define("qnms(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")

from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402

REPO_ID = "dockrl/probe"
H, W = 48, 64


def _to_numpy(value):
    if isinstance(value, torch.Tensor):
        return value.numpy()
    return np.asarray(value)


def load(root: str, out_dir: str) -> None:
    ds = LeRobotDataset(REPO_ID, root=root)
    columns: dict[str, list[np.ndarray]] = {}
    tasks: list[str] = []
    for i in range(len(ds)):
        item = ds[i]
        tasks.append(str(item["task"]))
        for key, value in item.items():
            if key == "task" or isinstance(value, str):
                continue
            arr = _to_numpy(value)
            if key in ds.meta.camera_keys:
                # (C, H, W) float in [0, 1] -> (H, W, C) uint8
                arr = np.clip(np.round(arr.transpose(1, 2, 0) * 255.0), 0, 255).astype(np.uint8)
            columns.setdefault(key, []).append(arr)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    np.savez(out / "frames.npz", **{k: np.stack(v) for k, v in columns.items()})
    meta = {
        "tasks": tasks,
        "num_frames": len(ds),
        "num_episodes": ds.meta.total_episodes,
        "camera_keys": list(ds.meta.camera_keys),
        "video_keys": list(ds.meta.video_keys),
        "task_table": [str(t) for t in ds.meta.tasks.index],
        "stats_keys": sorted(ds.meta.stats.keys()) if ds.meta.stats else [],
        "dtypes": {k: str(np.stack(v).dtype) for k, v in columns.items()},
    }
    (out / "meta.json").write_text(json.dumps(meta, indent=1))


def frame_image(k: int) -> np.ndarray:
    img = np.zeros((H, W, 3), dtype=np.uint8)
    img[..., 0] = (20 * k) % 255
    img[10:20, 10 + k : 20 + k, 1] = 255
    return img


def create(root: str, mode: str, out_dir: str) -> None:
    dtype = {"video": "video", "image": "image"}[mode]
    features = {
        "observation.state": {"dtype": "float32", "shape": (3,), "names": ["d", "phi", "alpha"]},
        "action": {"dtype": "int64", "shape": (1,), "names": ["action_index"]},
        "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
        "observation.images.head": {
            "dtype": dtype,
            "shape": (H, W, 3),
            "names": ["height", "width", "channels"],
        },
    }
    ds = LeRobotDataset.create(
        REPO_ID,
        fps=4,
        features=features,
        root=root,
        robot_type="probe_bot",
        use_videos=mode == "video",
    )
    lengths = [5, 6, 7]
    task_names = ["dock forward", "dock backward"]
    rows: dict[str, list[np.ndarray]] = {}
    tasks: list[str] = []
    for e, n in enumerate(lengths):
        for k in range(n):
            frame = {
                "observation.state": np.array([40 - 2.5 * k, 0.1 * e, -0.05 * k], np.float32),
                "action": np.array([k % 3], np.int64),
                "next.reward": np.array([1.0 if k == n - 1 else 0.0], np.float32),
                "next.done": np.array([k == n - 1], bool),
                "observation.images.head": frame_image(k),
                "task": task_names[e % 2],
            }
            tasks.append(frame["task"])
            for key, value in frame.items():
                if key != "task":
                    rows.setdefault(key, []).append(np.asarray(value))
            ds.add_frame(dict(frame))
        ds.save_episode()
    ds.finalize()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    np.savez(out / "expected.npz", **{k: np.stack(v) for k, v in rows.items()})
    (out / "expected.json").write_text(json.dumps({"tasks": tasks, "lengths": lengths}))


COMMANDS = {"load": load, "create": create}


def batch(jobs_file: str) -> None:
    for command, *args in json.loads(Path(jobs_file).read_text()):
        COMMANDS[command](*args)


if __name__ == "__main__":
    command, *args = sys.argv[1:]
    {**COMMANDS, "batch": batch}[command](*args)

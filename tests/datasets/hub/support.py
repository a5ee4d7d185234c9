"""Tiny hand-built LeRobot v3.0 datasets for the hub tests (no writer needed)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

GRID_SPEC: dict[str, Any] = {
    "variables": [
        {"name": "x", "range": [0, 4], "integer": True},
        {"name": "y", "range": [0, 4], "integer": True},
    ]
}


def make_dataset(
    root: Path,
    lengths: Sequence[int] = (3, 4),
    *,
    offset: float = 0.0,
    states: Sequence[int] | None = None,
    discretizer: dict[str, Any] | None = None,
) -> Path:
    """A dataset with ``len(lengths)`` episodes; ``states``: one state index per frame."""
    n = int(sum(lengths))
    episode = np.repeat(np.arange(len(lengths)), lengths)
    frame = np.concatenate([np.arange(k) for k in lengths]) if n else np.zeros(0, int)
    x = (frame.astype(np.float32) + offset).astype(np.float32)
    cols: dict[str, Any] = {
        "observation.state": pa.array([[v, 2 * v] for v in x.tolist()], pa.list_(pa.float32(), 2)),
        "action": pa.array((frame % 2).tolist(), pa.int64()),
        "timestamp": pa.array((frame / 10).tolist(), pa.float32()),
        "frame_index": pa.array(frame.tolist(), pa.int64()),
        "episode_index": pa.array(episode.tolist(), pa.int64()),
        "index": pa.array(list(range(n)), pa.int64()),
        "task_index": pa.array([0] * n, pa.int64()),
    }
    if states is not None:
        cols["observation.state_index"] = pa.array(
            [[int(s)] for s in states], pa.list_(pa.int64(), 1)
        )
    (root / "data" / "chunk-000").mkdir(parents=True)
    (root / "meta").mkdir(exist_ok=True)
    pq.write_table(pa.table(cols), root / "data" / "chunk-000" / "file-000.parquet")
    info = {
        "codebase_version": "v3.0",
        "fps": 10,
        "total_episodes": len(lengths),
        "total_frames": n,
        "features": {"observation.state": {"dtype": "float32", "shape": [2], "names": ["x", "y"]}},
    }
    (root / "meta" / "info.json").write_text(json.dumps(info), encoding="utf-8")
    stats = {
        "observation.state": {
            "mean": [float(x.mean()) if n else 0.0, float(2 * x.mean()) if n else 0.0],
            "max": [float(x.max()) if n else 0.0, float(2 * x.max()) if n else 0.0],
            "count": [n],
        }
    }
    (root / "meta" / "stats.json").write_text(json.dumps(stats), encoding="utf-8")
    if discretizer is not None:
        meta = {"discretizer": discretizer}
        (root / "meta" / "dockrl.json").write_text(json.dumps(meta), encoding="utf-8")
    return root


def test_make_dataset_builds_the_declared_episodes(tmp_path: Path) -> None:
    root = make_dataset(tmp_path / "ds", (2, 3), states=[0, 1, 1, 2, 3])
    table = pq.read_table(root / "data" / "chunk-000" / "file-000.parquet")
    assert table.column("episode_index").to_pylist() == [0, 0, 1, 1, 1]
    assert table.column("frame_index").to_pylist() == [0, 1, 0, 1, 2]
    assert json.loads((root / "meta" / "info.json").read_text())["total_frames"] == 5

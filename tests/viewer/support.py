"""Helpers of the viewer tests: a small dataset with everything the page shows, HTML parsing."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any
from urllib.parse import unquote

import numpy as np

from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.writer import write_dataset

SCRIPT_RE = re.compile(r'<script type="application/json" id="([^"]+)">(.*?)</script>', re.S)
#: Episode colours of the ``rich_dataset`` camera (RGB), one per episode.
COLOURS = [(220, 30, 30), (30, 30, 220), (30, 200, 30)]
LABELS = ["F", "B", "L", "R", "TL", "TR"]


def embedded(html_path: Path) -> dict[str, Any]:
    """Every JSON script block of a viewer page, by element id."""
    text = html_path.read_text(encoding="utf-8")
    return {m.group(1): json.loads(m.group(2)) for m in SCRIPT_RE.finditer(text)}


def referenced_files(html_path: Path, blocks: dict[str, Any]) -> list[Path]:
    """The files an episode record points at (videos, image frames), resolved."""
    out: list[Path] = []
    for key, block in blocks.items():
        if not key.startswith("dockrl-episode-"):
            continue
        for cam in block["cameras"].values():
            urls = [cam["src"]] if cam["kind"] == "video" else cam["frames"]
            out += [(html_path.parent / unquote(u)).resolve() for u in urls]
    return out


def rich_dataset(root: Path, *, one_video_file_per_episode: bool = True) -> Path:
    """3 episodes (5, 7, 6 frames, fps 4): state with NaNs, labelled actions, reward,
    success, one camera whose colour differs per episode, a sidecar and an ingest report."""
    lengths = [5, 7, 6]
    features = {
        "observation.state": Feature("float32", (3,), ["size_left", "size_right", "head_pan"]),
        "action": Feature("int64", (1,), LABELS),
        "next.reward": Feature("float32", (1,)),
        "next.done": Feature("bool", (1,)),
        "next.success": Feature("bool", (1,)),
        "observation.images.head": Feature("video", (32, 48, 3), ["height", "width", "channels"]),
    }

    def episodes() -> Any:
        for e, n in enumerate(lengths):
            k = np.arange(n, dtype=np.float32)
            state = np.stack([30 - 1.5 * k, 25 + 0.3 * k, 1.2 + 0.01 * k], axis=1)
            state[1, 0] = np.nan  # an absent marker
            img = np.zeros((n, 32, 48, 3), np.uint8)
            img[...] = COLOURS[e]
            reward = np.zeros((n, 1), np.float32)
            reward[-1] = 1.0
            done = np.zeros((n, 1), bool)
            done[-1] = True
            success = done & (e != 1)
            yield (
                {
                    "observation.state": state,
                    "action": (np.arange(n) % 6).reshape(n, 1),
                    "next.reward": reward,
                    "next.done": done,
                    "next.success": success,
                    "observation.images.head": img,
                },
                "dock backward" if e != 2 else "dock backward from the left",
            )

    sources = [str(root.parent / f"rec_{e}.mcap") for e in range(3)]
    metadata = {
        "actions": LABELS,
        "episodes": {
            str(e): {
                "source_file": sources[e],
                "augmented": e == 2,
                "transform": "mirror" if e == 2 else "identity",
            }
            for e in range(3)
        },
    }
    kwargs: dict[str, Any] = {"video_files_size_in_mb": 0} if one_video_file_per_episode else {}
    write_dataset(root, episodes(), fps=4, features=features, metadata=metadata, **kwargs)
    report = {
        "summary": {
            "files": 3,
            "files_ok": 3,
            "episodes": 3,
            "frames": 18,
            "dropped": {"stale:/camera": 2},
        },
        "files": [
            {
                "path": sources[0],
                "status": "ok",
                "frames": 5,
                "dropped": {"stale:/camera": 2},
                "sync_age_s": {"/camera": {"p50": 0.01, "p95": 0.04}},
                "warnings": [],
            },
            {
                "path": sources[1],
                "status": "ok",
                "frames": 7,
                "dropped": {},
                "sync_age_s": {},
                "warnings": [],
            },
        ],
    }
    (root.parent / f"{root.name}.ingest-report.json").write_text(json.dumps(report))
    return root


def tree_files(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` with its bytes (to check an input was not modified)."""
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }

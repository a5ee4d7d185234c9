"""Builders shared by the dataset-format tests (tiny, deterministic data)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.video import VideoConfig
from dockrl.datasets.lerobot.writer import DatasetWriter

H, W = 48, 64
TASKS = ("dock forward", "dock forward from the left")


def fixture_features(visual: str = "video") -> dict[str, Feature]:
    """The features of tests/fixtures/lerobot-0.4.4-written (see its README)."""
    return {
        "observation.state": Feature("float32", (3,), ["d", "phi", "alpha"]),
        "action": Feature("int64", (1,), ["action_index"]),
        "next.reward": Feature("float32", (1,)),
        "next.done": Feature("bool", (1,)),
        "observation.images.head": Feature(visual, (H, W, 3), ["height", "width", "channels"]),
    }


def fixture_image(k: int) -> np.ndarray:
    """Frame k as in the fixture README: red (20k) % 255, a green 10x10 square."""
    img = np.zeros((H, W, 3), dtype=np.uint8)
    img[..., 0] = (20 * k) % 255
    img[10:20, 10 + k : 20 + k, 1] = 255
    return img


def fixture_frame(e: int, k: int, n: int) -> dict[str, Any]:
    """Frame k of episode e (length n), fixture-like; phi/alpha deterministic."""
    return {
        "observation.state": np.array([40 - 2.5 * k, 0.1 * e - 0.02 * k, 0.03 * k], np.float32),
        "action": np.array([4 if k % 4 == 0 else 0], np.int64),
        "next.reward": np.array([1.0 if k == n - 1 else 0.0], np.float32),
        "next.done": np.array([k == n - 1]),
        "observation.images.head": fixture_image(k),
    }


def write_fixture_like(
    root: Path,
    *,
    visual: str = "video",
    lengths: tuple[int, ...] = (8, 10, 12),
    fps: int = 2,
    **kwargs: Any,
) -> Path:
    """Write the fixture's layout with dockrl (episode e gets task TASKS[e // 2])."""
    kwargs.setdefault("video", VideoConfig(preset=12))
    with DatasetWriter(
        root, fps=fps, features=fixture_features(visual), robot_type="kinematic_base", **kwargs
    ) as writer:
        for e, n in enumerate(lengths):
            for k in range(n):
                writer.add_frame(fixture_frame(e, k, n), TASKS[min(e // 2, 1)])
            writer.save_episode()
    return root

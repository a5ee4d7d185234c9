"""Tiny datasets for the discretize / augment / coverage tests (image mode: lossless, fast)."""

from __future__ import annotations

import hashlib
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.writer import write_dataset

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures" / "lerobot-0.4.4-written"
H, W = 12, 16
DOCK = ["F", "B", "L", "R", "TL", "TR"]


def copy_fixture(mode: str, dest: Path) -> Path:
    """A copy of the lerobot-written fixture (``image`` or ``video``) under ``dest``."""
    out = dest / f"fixture-{mode}"
    shutil.copytree(FIXTURES / mode, out)
    return out


def tree_hashes(root: Path) -> dict[str, str]:
    """sha256 of every file under ``root`` (relative path -> digest)."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def image(e: int, k: int) -> np.ndarray:
    """An asymmetric frame so a horizontal flip is visible."""
    img = np.zeros((H, W, 3), dtype=np.uint8)
    img[..., 0] = np.arange(W, dtype=np.uint8)[None, :] * 10
    img[2:5, 1 + k % 8 : 4 + k % 8, 1] = 200 + e
    return img


def forward_dataset(
    root: Path,
    states: Sequence[np.ndarray],
    actions: Sequence[Sequence[int]] | None = None,
    *,
    action_names: list[str] | None = None,
    action_feature: Feature | None = None,
    extra: dict[str, tuple[Feature, Sequence[np.ndarray]]] | None = None,
    tasks: Sequence[str] | None = None,
    images: bool = True,
    video: bool = False,
) -> Path:
    """Episodes of forward-docking states ``(T, 3)`` (d, phi, alpha), reward on the last frame."""
    features: dict[str, Feature] = {
        "observation.state": Feature("float32", (3,), ["d", "phi", "alpha"]),
        "action": action_feature or Feature("int64", (1,), action_names or ["action_index"]),
        "next.reward": Feature("float32", (1,)),
        "next.done": Feature("bool", (1,)),
    }
    if images:
        features["observation.images.head"] = Feature(
            "video" if video else "image", (H, W, 3), ["height", "width", "channels"]
        )
    for key, (feat, _) in (extra or {}).items():
        features[key] = feat
    episodes = []
    for e, st in enumerate(states):
        n = len(st)
        cols: dict[str, Any] = {
            "observation.state": np.asarray(st, np.float32),
            "next.reward": np.array([[float(k == n - 1)] for k in range(n)], np.float32),
            "next.done": np.array([[k == n - 1] for k in range(n)]),
        }
        if actions is None:
            cols["action"] = np.array([[k % 6] for k in range(n)], np.int64)
        else:
            cols["action"] = np.asarray(actions[e]).reshape(n, -1)
        if images:
            cols["observation.images.head"] = np.stack([image(e, k) for k in range(n)])
        for key, (_, values) in (extra or {}).items():
            cols[key] = np.asarray(values[e])
        episodes.append((cols, (tasks or ["dock forward"] * len(states))[e]))
    if not video:
        return write_dataset(root, episodes, fps=5, features=features, use_videos=False)
    from dockrl.datasets.lerobot.video import VideoConfig

    config = VideoConfig(codec="libx264", preset="ultrafast")
    return write_dataset(root, episodes, fps=5, features=features, video=config)


def forbid_pixel_work(monkeypatch: Any) -> None:
    """Make any video decode or encode (and PNG decode) fail the test."""
    import dockrl.datasets.lerobot._video_files as files_mod
    import dockrl.datasets.lerobot.reader as reader_mod
    import dockrl.datasets.lerobot.reuse as reuse_mod

    def forbidden(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("pixels were decoded or encoded")

    for module, name in (
        (reader_mod, "decode_frames"),
        (reader_mod, "iter_frames"),
        (files_mod, "VideoEncoder"),
        (reuse_mod, "decode_png"),
    ):
        monkeypatch.setattr(module, name, forbidden)


def ramp(n: int, e: int = 0) -> np.ndarray:
    """A forward approach: d from 44 down in 2.5 cm steps, phi and alpha drifting."""
    k = np.arange(n, dtype=np.float64)
    return np.stack([44.0 - 2.5 * k, 0.5 * e - 0.4 * k, 0.3 - 0.05 * k], axis=-1)

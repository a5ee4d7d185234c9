"""Tests of dockrl.datasets.lerobot._video_files: one numbering for own and adopted video files."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dockrl.datasets.lerobot._video_files import CameraFiles, SourceVideo, Span, file_position
from dockrl.datasets.lerobot.info import DatasetInfo
from dockrl.datasets.lerobot.video import VideoConfig


def _camera(root: Path, *, file_size_mb: float = 200.0, chunks_size: int = 1000) -> CameraFiles:
    info = DatasetInfo(fps=5, features={})
    return CameraFiles(
        root,
        "cam",
        info.video_file,
        width=16,
        height=16,
        fps=5,
        config=VideoConfig(codec="libx264", preset="ultrafast"),
        chunks_size=chunks_size,
        file_size_mb=file_size_mb,
    )


def test_file_positions_fill_chunks() -> None:
    assert [file_position(n, 2) for n in range(5)] == [(0, 0), (0, 1), (1, 0), (1, 1), (2, 0)]


def test_adopted_and_own_files_share_one_sequence(tmp_path: Path) -> None:
    src = tmp_path / "src.mp4"
    src.write_bytes(b"not decoded")
    cam = _camera(tmp_path / "out", chunks_size=2)
    assert cam.adopt(SourceVideo(src, 1.0, 2.0)) == Span(0, 0, 1.0, 2.0)
    assert cam.start_own() == (0, 1, 0.0)
    assert cam.encoder is not None
    for _ in range(3):
        cam.encoder.add(np.zeros((16, 16, 3), np.uint8))
    assert cam.adopt(SourceVideo(src, 3.0, 4.0)) == Span(0, 0, 3.0, 4.0)  # same file, once
    other = tmp_path / "other.mp4"
    other.write_bytes(b"x")
    assert cam.adopt(SourceVideo(other, 0.0, 1.0)) == Span(1, 0, 0.0, 1.0)
    assert cam.start_own() == (0, 1, 3 / 5)  # the own file continues
    cam.close()
    root = tmp_path / "out/videos/cam"
    assert (root / "chunk-000/file-000.mp4").read_bytes() == b"not decoded"
    assert (root / "chunk-001/file-000.mp4").read_bytes() == b"x"
    assert (root / "chunk-000/file-001.mp4").stat().st_size > 0
    assert cam.first_file == root / "chunk-000/file-000.mp4"


def test_own_file_rolls_over_at_the_size_limit(tmp_path: Path) -> None:
    cam = _camera(tmp_path, file_size_mb=0.0)
    assert cam.start_own() == (0, 0, 0.0)
    assert cam.encoder is not None
    cam.encoder.add(np.zeros((16, 16, 3), np.uint8))
    assert cam.start_own() == (0, 1, 0.0)
    cam.abort()

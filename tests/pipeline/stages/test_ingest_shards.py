"""Tests of dockrl.pipeline.stages.ingest_shards: N shards + merge = one writer, byte for byte."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.errors import EncodingError
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from dockrl.pipeline.stages.ingest_shards import default_encoder_threads, shard_paths
from tests.mcap_builders import docking_messages, write_json
from tests.pipeline.stages.discretize_support import tree_hashes
from tests.pipeline.stages.test_ingest import _map, _recordings


def test_shards_are_contiguous_non_empty_and_balanced_by_bytes(tmp_path: Path) -> None:
    sizes = [100, 100, 100, 300, 50, 50]
    paths = []
    for i, n in enumerate(sizes):
        p = tmp_path / f"f{i}"
        p.write_bytes(b"x" * n)
        paths.append(str(p))
    assert shard_paths(paths, 2) == [paths[:3], paths[3:]]  # 300 + 400 bytes
    for n in (1, 2, 3, 4, 6):
        groups = shard_paths(paths, n)
        assert len(groups) == n and all(groups)
        assert [p for g in groups for p in g] == paths  # contiguous, input order
        most = max(sum(sizes[paths.index(p)] for p in g) for g in groups)
        assert most <= sum(sizes) / n + max(sizes), (n, groups)
    assert [len(g) for g in shard_paths(paths, 10)] == [1] * 6
    assert default_encoder_threads(2) >= 1


def _ingest(tmp_path: Path, files: list[Path], name: str, **kw: Any) -> Path:
    options = IngestOptions(encoder_threads=1, **kw)
    res = ingest(files, _map(tmp_path, "json"), tmp_path / name, options)
    return res.output


@pytest.mark.slow
def test_dataset_is_byte_identical_whatever_workers(tmp_path: Path) -> None:
    files = _recordings(tmp_path, "json", (3, 5, 4, 2, 3))
    one = _ingest(tmp_path, files, "w1", workers=1)
    reference = tree_hashes(one)
    videos = sorted(p for p in reference if p.startswith("videos/"))
    assert len(videos) == 5  # one video file per recording
    for workers in (2, 3):
        out = _ingest(tmp_path, files, f"w{workers}", workers=workers)
        assert tree_hashes(out) == reference, workers
        assert not list(tmp_path.glob(f".w{workers}.shards-*"))  # shards cleaned up
    reader = DatasetReader(one)
    assert [reader.metadata["episodes"][str(i)]["source_file"] for i in range(5)] == [
        str(f) for f in files
    ]
    report = json.loads((tmp_path / "w3.ingest-report.json").read_text())
    assert [f["episode_indices"] for f in report["files"]] == [[0], [1], [2], [3], [4]]
    assert report["summary"]["frames"] == 17


@pytest.mark.slow
def test_ray_shards_give_the_same_bytes(tmp_path: Path, ray_session: object) -> None:
    files = _recordings(tmp_path, "json", (3, 2, 4))
    local = _ingest(tmp_path, files, "local", workers=1)
    ray = _ingest(tmp_path, files, "ray", workers=2, executor="ray")
    assert tree_hashes(ray) == tree_hashes(local)


@pytest.mark.slow
def test_image_sizes_are_checked_against_the_first_recording_across_shards(
    tmp_path: Path,
) -> None:
    a = write_json(tmp_path / "a.mcap", docking_messages(2, camera=(16, 24)))
    b = write_json(tmp_path / "b.mcap", docking_messages(2, camera=(8, 8)))
    c = write_json(tmp_path / "c.mcap", docking_messages(3, camera=(16, 24)))
    tm = _map(tmp_path, "json")
    match = r"b\.mcap: topic .*: image size \[8, 8, 3\] differs from \[16, 24, 3\] in .*a\.mcap$"
    with pytest.raises(EncodingError, match=match):
        ingest([a, b, c], tm, tmp_path / "ds", IngestOptions(workers=3, image_mode=True))
    assert not (tmp_path / "ds").exists()
    res = ingest(
        [a, b, c], tm, tmp_path / "ds", IngestOptions(workers=3, on_error="skip", image_mode=True)
    )
    assert [f["status"] for f in res.report["files"]] == ["ok", "skipped", "ok"]
    assert [f["episode_indices"] for f in res.report["files"]] == [[0], [], [1]]
    assert [e.length for e in DatasetReader(res.output).episodes] == [2, 3]

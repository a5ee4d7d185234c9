"""Ingest of compressed rosbag2 bags: the same frames as the plain bag, inputs untouched,
file mode decompressed into a temporary beside the output that is gone afterwards."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from tests.corpus_cases import CASES
from tests.ros_builders import compress_bag_files, compress_db3_messages

FOLDER = "ros2-db3-evo-tf"


def _digest(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.mark.parametrize("workers", [0, 1])
@pytest.mark.parametrize("mode", ["file", "message"])
def test_compressed_corpus_bag_ingests_as_the_plain_one(
    corpus: Path, tmp_path: Path, mode: str, workers: int
) -> None:
    bag = tmp_path / "in" / FOLDER
    shutil.copytree(corpus / FOLDER, bag)
    (compress_bag_files if mode == "file" else compress_db3_messages)(bag)
    before = _digest(bag)
    tmap = CASES[FOLDER].map_path
    plain = ingest([corpus / FOLDER], tmap, tmp_path / "plain" / "ds", IngestOptions(workers=0))
    res = ingest([bag], tmap, tmp_path / "out" / "ds", IngestOptions(workers=workers))
    assert res.summary["frames"] == plain.summary["frames"] == CASES[FOLDER].frames
    a, b = DatasetReader(plain.output).episode(0), DatasetReader(res.output).episode(0)
    for key in ("observation.state", "action"):
        np.testing.assert_array_equal(a.frames[key], b.frames[key])
    assert _digest(bag) == before  # input only read
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["ds", "ds.ingest-report.json"]

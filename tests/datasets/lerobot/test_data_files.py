"""Tests of dockrl.datasets.lerobot._data_files: roll-over, dictionary pages, the column cache."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import dockrl.datasets.lerobot._data_files as data_files
from dockrl.datasets.lerobot._data_files import DataFiles, next_file_index
from dockrl.datasets.lerobot.info import DatasetInfo


def test_next_file_index() -> None:
    assert next_file_index(3, 4, 5) == (4, 0)
    assert next_file_index(0, 0, 2) == (0, 1)


def _table(n: int) -> pa.Table:
    return pa.table({"x": pa.array([0.5 * i for i in range(n)]), "i": pa.array(range(n))})


def test_files_roll_over_and_the_cache_keeps_the_numeric_columns(tmp_path: Path) -> None:
    files = DataFiles(tmp_path, DatasetInfo(fps=5, features={}).data_file, chunks_size=2,
                      file_size_mb=0.0)  # fmt: skip
    assert [files.write(_table(3), ["x", "i"]) for _ in range(3)] == [(0, 0), (0, 1), (1, 0)]
    files.close()
    assert [p.relative_to(tmp_path).as_posix() for p in files.files] == [
        "data/chunk-000/file-000.parquet",
        "data/chunk-000/file-001.parquet",
        "data/chunk-001/file-000.parquet",
    ]
    meta = pq.ParquetFile(files.files[0]).metadata.row_group(0)
    encodings = {meta.column(j).path_in_schema: meta.column(j).encodings for j in range(2)}
    assert "RLE_DICTIONARY" in str(encodings["i"]) and "DICTIONARY" not in str(encodings["x"])
    assert files.cache is not None and len(files.cache["x"]) == 3


def test_the_cache_is_dropped_over_its_size(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(data_files, "STATS_CACHE_MB", 0)
    files = DataFiles(tmp_path, DatasetInfo(fps=5, features={}).data_file, chunks_size=10,
                      file_size_mb=100.0)  # fmt: skip
    files.write(_table(10), ["x"])
    assert files.cache is None
    files.abort()

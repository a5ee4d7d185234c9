"""The data parquet files of a dataset being written (``data/chunk-CCC/file-FFF.parquet``).

:class:`DataFiles` appends each episode's rows (one row group per write) to
the open file until it reaches ``data_files_size_in_mb``, then starts the
next one (``chunks_size`` files per chunk). Dictionary pages are used only
for columns whose values repeat (integers, bools): on float columns they
cost several times the rest of the write and save nothing. Every page
carries a CRC32 (:data:`~dockrl.datasets.lerobot.tables.WRITE_OPTIONS`). The numeric
columns are also kept in memory, up to :data:`STATS_CACHE_MB`, so the
dataset quantiles need not read them back.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from dockrl.datasets.lerobot.tables import WRITE_OPTIONS

#: Numeric columns up to this size stay in memory for the dataset quantiles (else re-read).
STATS_CACHE_MB = 64


def next_file_index(chunk: int, file: int, chunks_size: int) -> tuple[int, int]:
    """The (chunk, file) after this one; a chunk holds ``chunks_size`` files.

    >>> next_file_index(0, 0, 1000), next_file_index(0, 999, 1000)
    ((0, 1), (1, 0))
    """
    file += 1
    if file >= chunks_size:
        return chunk + 1, 0
    return chunk, file


def _element(typ: pa.DataType) -> pa.DataType:
    return typ.value_type if pa.types.is_fixed_size_list(typ) else typ


class DataFiles:
    """Write tables into the data files under ``root`` (see the module docstring)."""

    def __init__(
        self,
        root: Path,
        path_of: Callable[[int, int], str],
        *,
        chunks_size: int,
        file_size_mb: float,
    ) -> None:
        self.root = root
        self._path_of = path_of
        self.chunks_size = chunks_size
        self.file_size_mb = file_size_mb
        self.chunk, self.file = 0, 0
        self._writer: pq.ParquetWriter | None = None
        self.files: list[Path] = []
        #: numeric column -> its arrow chunks in order; None once over the size limit
        self.cache: dict[str, list[pa.ChunkedArray]] | None = {}
        self._cache_bytes = 0

    def write(self, table: pa.Table, numeric: list[str]) -> tuple[int, int]:
        """Append ``table``; returns the (chunk, file) it went to."""
        if self._writer is None:
            path = self.root / self._path_of(self.chunk, self.file)
            path.parent.mkdir(parents=True, exist_ok=True)
            repeat = [f.name for f in table.schema if not pa.types.is_floating(_element(f.type))]
            self._writer = pq.ParquetWriter(
                path, table.schema, use_dictionary=repeat, **WRITE_OPTIONS
            )
            self.files.append(path)
        where = (self.chunk, self.file)
        self._writer.write_table(table)
        if self.cache is not None:
            self._cache_bytes += sum(table.column(k).nbytes for k in numeric)
            if self._cache_bytes > STATS_CACHE_MB * 1024 * 1024:
                self.cache = None  # too large: the quantiles read the columns back instead
            else:
                for key in numeric:
                    self.cache.setdefault(key, []).append(table.column(key))
        if self.files[-1].stat().st_size / (1024 * 1024) >= self.file_size_mb:
            self.close()
            self.chunk, self.file = next_file_index(self.chunk, self.file, self.chunks_size)
        return where

    def close(self) -> None:
        """Finish the open file."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def abort(self) -> None:
        """Close without caring about errors (the files are discarded)."""
        with contextlib.suppress(Exception):
            self.close()
        self._writer = None

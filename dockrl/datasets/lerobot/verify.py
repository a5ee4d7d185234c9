"""``dockrl verify DATASET``: is every file of a dataset as it was written?

:func:`verify_dataset`

1. compares every file the sidecar records (``files``: size and SHA-256 at
   write time, :mod:`~dockrl.datasets.lerobot.checksums`) with its record,
   before anything else reads them, and refuses a data or video file the
   episodes use that is not recorded;
2. opens the dataset (the reader's consistency checks: totals, rows, paths)
   and reads every data parquet file whole, one row group at a time, verifying
   the page CRC32s of the pages that carry one;
3. for video files without a record, opens each one's stream (a file that
   is not a video is found; a flipped byte inside the stream is not).

The first problem raises :class:`~dockrl.errors.DatasetIntegrityError` (or
the reader's :class:`~dockrl.errors.DatasetError`) naming the file, as one
line. A dataset without recorded hashes (written by lerobot or by dockrl
before they were recorded) gets steps 2 and 3 and a :class:`VerifyReport`
that says what could not be checked. :func:`check_recorded_files` is step 1
alone, on a directory (``hub commit`` runs it before storing anything).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa

from dockrl.datasets.lerobot.checksums import check_file, parse_records
from dockrl.datasets.lerobot.info import SIDECAR_PATH
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.tables import arrow_problem, open_parquet
from dockrl.datasets.lerobot.video import probe_video_info
from dockrl.errors import DatasetError, DatasetIntegrityError
from dockrl.io.jsonio import read_json_object


@dataclass(frozen=True)
class VerifyReport:
    """What :func:`verify_dataset` checked (it raises on the first problem)."""

    root: Path
    #: True when the sidecar records the files' hashes
    recorded: bool
    #: files compared with their recorded size and SHA-256
    hashed: int
    #: data parquet files read whole with their page checksums verified
    data_files: int
    #: video files (all of them; only opened when not recorded)
    video_files: int

    def summary(self) -> str:
        """One line for the CLI."""
        if self.recorded:
            return (
                f"{self.root}: ok: {self.hashed} file(s) match the size and sha256 recorded at"
                f" write time; {self.data_files} data file(s) read back with their page checksums"
            )
        return (
            f"{self.root}: ok as far as it can tell: no file hashes recorded (meta/dockrl.json"
            f" has no 'files': written by lerobot or an older dockrl); {self.data_files} data"
            f" file(s) read back (page checksums verified where the writer stored them),"
            f" {self.video_files} video file(s) opened; a flipped byte in a video, or in a"
            " parquet file written without page checksums, can go unnoticed"
        )


def check_recorded_files(
    root: Path, sidecar: Mapping[str, Any] | None, skip: Callable[[str], bool] = lambda rel: False
) -> int:
    """Compare each file under ``root`` that the ``sidecar`` content records (but those
    ``skip`` names) with its record; returns how many were compared (0: none recorded)."""
    raw = (sidecar or {}).get("files")
    records = {} if raw is None else parse_records(raw, f"{root / SIDECAR_PATH}: files")
    checked = 0
    for rel, record in sorted(records.items()):
        if not skip(rel):
            check_file(root / rel, record)
            checked += 1
    return checked


def _read_whole(path: Path) -> None:
    """Decode every page of a parquet file (one row group in memory at a time)."""
    try:
        pf = open_parquet(path)
        for i in range(pf.metadata.num_row_groups):
            pf.read_row_group(i)
    except (pa.ArrowException, OSError) as err:
        msg = f"{path}: corrupt parquet file: {arrow_problem(err)}"
        raise DatasetIntegrityError(msg) from err


def verify_dataset(root: str | Path) -> VerifyReport:
    """Check the dataset at ``root`` (see the module docstring)."""
    root = Path(root)
    sidecar = root / SIDECAR_PATH
    # the hashes first: a changed file is named as such, not by the symptom it causes
    hashed = check_recorded_files(
        root, read_json_object(sidecar, DatasetError) if sidecar.is_file() else None
    )
    reader = DatasetReader(root)
    records = reader.file_records
    videos = sorted(
        {
            reader.source_video(i, key).path
            for i in range(reader.num_episodes)
            for key in reader.info.video_keys
        }
    )
    used = [*reader.data_files, *videos]
    if records is not None:
        for path in used:
            if path.relative_to(root).as_posix() not in records:
                msg = (
                    f"{path}: used by meta/episodes but not recorded in {SIDECAR_PATH} 'files'"
                    " (added or renamed after the dataset was written)"
                )
                raise DatasetIntegrityError(msg)
    for path in reader.data_files:
        _read_whole(path)
    if records is None:
        for path in videos:
            probe_video_info(path)
    return VerifyReport(root, records is not None, hashed, len(reader.data_files), len(videos))

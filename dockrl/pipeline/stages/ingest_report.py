"""Ingest, the report: one entry per input file and their summary.

The report (``DIR.ingest-report.json`` beside the dataset by default) holds
``dataset``, ``topic_map``, ``summary`` (:func:`summarize`), ``files`` (one
:func:`file_entry` per input, in input order) and the topic map's ``warnings``.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

from dockrl.datasets.recordings.ros2_schemas import as_header_says
from dockrl.errors import DockrlError


def file_entry(
    path: str, stats: dict[str, Any], episode_indices: list[int], error: DockrlError | None
) -> dict[str, Any]:
    """One file's report entry: ``stats`` (its ``("stats", ...)`` event) when it was
    written, empty counts and the ``error`` when it was skipped."""
    entry: dict[str, Any] = {"path": path, "status": "skipped" if error is not None else "ok"}
    if error is not None:
        entry.update(
            episodes=0,
            frames=0,
            dropped={},
            sync_age_s={},
            warnings=[],
            checks=[],
            decoded_with={},
            cdr_big_endian={},
        )
        entry["error"] = str(error)
    else:
        entry.update(stats)
    entry["episode_indices"] = episode_indices
    return entry


def big_endian_as_is(report: dict[str, Any]) -> list[str]:
    """The topics of a report decoded big-endian because their CDR header says so (not
    listed in ``cdr_little_endian``), sorted."""
    return sorted({t for f in report["files"] for t in as_header_says(f["cdr_big_endian"])})


def summarize(files: list[dict[str, Any]]) -> dict[str, Any]:
    """The report's ``summary``: counts over the files' entries."""
    dropped: Counter[str] = Counter()
    for f in files:
        dropped.update(f.get("dropped", {}))
    return {
        "files": len(files),
        "files_ok": sum(f["status"] == "ok" for f in files),
        "files_skipped": sum(f["status"] != "ok" for f in files),
        "episodes": sum(f["episodes"] for f in files),
        "empty_episodes": sum(f.get("empty_episodes", 0) for f in files),
        "frames": sum(f["frames"] for f in files),
        "dropped": dict(sorted(dropped.items())),
    }


def default_report_path(out: Path) -> Path:
    """``DIR.ingest-report.json`` beside the dataset directory.

    >>> default_report_path(Path("data/demos")).as_posix()
    'data/demos.ingest-report.json'
    """
    return out.parent / f"{out.name}.ingest-report.json"

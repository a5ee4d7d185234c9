"""Tests of dockrl/pipeline/stages/ingest_report.py: the files' entries and their summary."""

from __future__ import annotations

from dockrl.datasets.recordings.ros2_schemas import AS_HEADER_SAYS, AS_LITTLE_ENDIAN
from dockrl.errors import SourceError
from dockrl.pipeline.stages.ingest_report import big_endian_as_is, file_entry, summarize


def _ok(path: str, episodes: int, frames: int, dropped: dict[str, int]) -> dict[str, object]:
    stats = {"episodes": episodes, "frames": frames, "dropped": dropped, "empty_episodes": 1}
    return file_entry(path, stats, list(range(episodes)), None)


def test_a_skipped_file_has_empty_counts_and_its_error() -> None:
    entry = file_entry("b.mcap", {"episodes": 9}, [], SourceError("b.mcap: bad magic"))
    assert entry["status"] == "skipped" and entry["error"] == "b.mcap: bad magic"
    assert (entry["episodes"], entry["frames"], entry["dropped"]) == (0, 0, {})
    assert entry["episode_indices"] == []  # its stats are not used


def test_summary_adds_the_files_up() -> None:
    files = [
        _ok("a.mcap", 2, 30, {"stale:/cam": 3, "missing:/odom": 1}),
        file_entry("b.mcap", {}, [], SourceError("b.mcap: bad magic")),
        _ok("c.mcap", 1, 12, {"stale:/cam": 2}),
    ]
    assert files[0]["episode_indices"] == [0, 1] and files[0]["status"] == "ok"
    assert summarize(files) == {
        "files": 3,
        "files_ok": 2,
        "files_skipped": 1,
        "episodes": 3,
        "empty_episodes": 2,
        "frames": 42,
        "dropped": {"missing:/odom": 1, "stale:/cam": 5},  # sorted by reason
    }


def test_big_endian_topics_are_those_decoded_as_the_header_says() -> None:
    files = [
        {"cdr_big_endian": {"/b": AS_HEADER_SAYS, "/a": AS_LITTLE_ENDIAN}},
        {"cdr_big_endian": {"/b": AS_HEADER_SAYS, "/0": AS_HEADER_SAYS}},
        {"cdr_big_endian": {}},
    ]
    assert big_endian_as_is({"files": files}) == ["/0", "/b"]  # once each, sorted

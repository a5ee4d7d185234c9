"""ROS 1 bags through ingest: clock_reset episodes (read as stored, by scanning the
chunks) and a damaged index read by scanning, with one ``warning:`` line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dockrl.cli import main
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from tests.ros_builders import TURTLE_MAP, RosMsg, turtle_messages, write_ros1


def _runs(path: Path, n: int) -> Path:
    """``n`` runs of the turtle, each restarting the clock (as an RL log does)."""
    msgs: list[RosMsg] = []
    for _ in range(n):
        msgs += turtle_messages(1.0)
    return write_ros1(path, msgs, chunk_threshold=512)


def test_clock_reset_splits_a_ros1_bag_into_its_runs(tmp_path: Path) -> None:
    bag = _runs(tmp_path / "runs.bag", 3)
    (tmp_path / "m.toml").write_text(TURTLE_MAP + '[episodes]\nsplit = "clock_reset"\n')
    res = ingest([bag], tmp_path / "m.toml", tmp_path / "ds", IngestOptions(workers=0))
    reader = DatasetReader(res.output)
    assert reader.num_episodes == 3 and res.summary["frames"] == 15
    assert [len(reader.episode(i).frames["action"]) for i in range(3)] == [5, 5, 5]


def test_damaged_index_ingests_with_one_warning_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bag = write_ros1(tmp_path / "t.bag", turtle_messages(2.0), chunk_threshold=512)
    data = bytearray(bag.read_bytes())
    at = data.index(b"\x0a\x00\x00\x00count=") + 10
    data[at : at + 4] = (9999).to_bytes(4, "little")  # the index no longer adds up
    bag.write_bytes(bytes(data))
    (tmp_path / "m.toml").write_text(TURTLE_MAP)
    out = tmp_path / "ds"
    main(["ingest", str(bag), "--topic-map", str(tmp_path / "m.toml"), "--out", str(out)])
    err = capsys.readouterr().err
    warnings = [ln for ln in err.splitlines() if ln.startswith("warning: ")]
    assert len(warnings) == 1 and warnings[0].startswith(
        f"warning: {bag}: its index is damaged or inconsistent (AssertionError"
    )
    report = json.loads((tmp_path / "ds.ingest-report.json").read_text())
    assert report["files"][0]["checks"] == [warnings[0].split(f"{bag}: ", 1)[1]]
    assert DatasetReader(out).num_frames == 10
    from dockrl.datasets.recordings.inspect import format_summary, summarize

    summary = summarize(bag)
    assert summary.notes == report["files"][0]["checks"]
    assert format_summary(summary).splitlines()[-1] == f"  note: {summary.notes[0]}"

"""Tests of the `dockrl ingest` command (click CliRunner through dockrl.cli.app)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from dockrl.cli import app, main
from dockrl.datasets.lerobot.reader import DatasetReader
from tests.mcap_builders import docking_messages, topic_map_toml, write_float64, write_ros2


def _setup(tmp_path: Path) -> tuple[Path, Path]:
    rec = tmp_path / "recs"
    rec.mkdir()
    write_ros2(rec / "a.mcap", docking_messages(4))
    write_ros2(rec / "b.mcap", docking_messages(3))
    tm = tmp_path / "map.toml"
    tm.write_text(topic_map_toml("ros2"))
    return rec, tm


def test_ingest_command_writes_dataset_and_report(tmp_path: Path) -> None:
    rec, tm = _setup(tmp_path)
    out, report = tmp_path / "ds", tmp_path / "rep.json"
    args = [
        "ingest", str(rec), "--topic-map", str(tm), "--out", str(out), "--report", str(report),
        "--workers", "2", "--image-mode",
    ]  # fmt: skip
    result = CliRunner().invoke(app, args, catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert f"dataset: {out} (2 episodes, 7 frames, 0 file(s) skipped)" in result.output
    assert f"report: {report}" in result.output
    reader = DatasetReader(out)
    assert [e.length for e in reader.episodes] == [4, 3]
    assert reader.info.features["observation.images.head"].dtype == "image"
    data = json.loads(report.read_text())
    assert [Path(f["path"]).name for f in data["files"]] == ["a.mcap", "b.mcap"]


def test_ingest_command_skip_reports_bad_file(tmp_path: Path) -> None:
    rec, tm = _setup(tmp_path)
    (rec / "c.mcap").write_text("garbage")
    out = tmp_path / "ds"
    args = ["ingest", str(rec), "--topic-map", str(tm), "--out", str(out), "--on-error", "skip",
            "--video-codec", "libx264", "--workers", "0"]  # fmt: skip
    result = CliRunner().invoke(app, args, catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert "1 file(s) skipped" in result.output
    report = json.loads((tmp_path / "ds.ingest-report.json").read_text())
    assert report["files"][2]["status"] == "skipped"
    assert "not an MCAP file" in report["files"][2]["error"]
    assert DatasetReader(out).info.features["observation.images.head"].dtype == "video"


def test_ingest_command_bad_file_is_one_line_error(tmp_path: Path, capsys: object) -> None:
    rec, tm = _setup(tmp_path)
    (rec / "c.mcap").write_bytes(b"")
    out = tmp_path / "ds"
    try:
        main(["ingest", str(rec), "--topic-map", str(tm), "--out", str(out), "--workers", "0"])
    except SystemExit as exit_:
        assert exit_.code == 1
    else:  # pragma: no cover
        raise AssertionError("expected exit 1")
    err = capsys.readouterr().err  # type: ignore[attr-defined]
    assert err.strip().splitlines() == [
        f"dockrl: error: {rec / 'c.mcap'}: empty file (not an MCAP recording)"
    ]
    assert not out.exists()


PLOT_MAP = """
fps = 10
task = "plot"
[clock]
topic = "/good"
[state]
topic = "/good"
fields = ["data"]
dtype = "float64"
[action]
topic = "/good"
fields = ["data"]
dtype = "float64"
"""


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # stats of 1e185
def test_ingest_command_warns_about_topics_decoded_big_endian(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rec = write_float64(tmp_path / "pj.mcap", {"/good": [0.0, 3.3, 6.6]})
    fixed = 'cdr_little_endian = ["/good"]\n' + PLOT_MAP
    for name, text in (("as-is", PLOT_MAP), ("fixed", fixed)):
        tm = tmp_path / f"{name}.toml"
        tm.write_text(text)
        argv = ["ingest", str(rec), "--topic-map", str(tm), "--out", str(tmp_path / name)]
        main([*argv, "--workers", "0", "--video-codec", "libx264"])
        out, err = capsys.readouterr()
        assert "dataset: " in out
        warning = [line for line in err.splitlines() if line.startswith("warning:")]
        same = f"warning: {tm}: state and action read the same fields (/good data)"
        assert warning[0].startswith(same)  # this map's action is its state (plausible.py)
        warning = warning[1:]
        if name == "as-is":
            assert warning == [
                "warning: /good: the CDR header says big-endian, decoded as such (rare in ROS 2; "
                "if the values look wrong, list them in the topic map's cdr_little_endian)"
            ]
        else:
            assert warning == []

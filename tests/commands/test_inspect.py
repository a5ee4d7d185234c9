"""Tests of the `dockrl inspect` command."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest
from click.testing import CliRunner

from dockrl.cli import app, main
from tests.mcap_builders import write_float64
from tests.ros_builders import CMD, POSE, turtle_messages, write_ros1, write_rosbag2


def test_inspect_prints_tables_and_json(tmp_path: Path) -> None:
    a = write_ros1(tmp_path / "a.bag", turtle_messages(2.0))
    b = write_rosbag2(tmp_path / "b", turtle_messages(1.0))
    res = CliRunner().invoke(app, ["inspect", str(a), str(b)], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    assert lines[0] == f"{a}  (ros1, 1.98 s, 110 messages)"
    assert f"{b}  (rosbag2-sqlite, 0.98 s, 55 messages)" in lines
    res = CliRunner().invoke(app, ["inspect", str(tmp_path), "--json"], catch_exceptions=False)
    out = json.loads(res.output)
    assert out["messages"] == 165 and len(out["inputs"]) == 2
    assert {t["topic"]: t["count"] for t in out["topics"]} == {POSE: 150, CMD: 15}


def test_inspect_suggest_map_writes_a_skeleton(tmp_path: Path) -> None:
    a = write_ros1(tmp_path / "a.bag", turtle_messages(2.0))
    skel = tmp_path / "map.toml"
    res = CliRunner().invoke(app, ["inspect", str(a), "--suggest-map", str(skel)])
    assert res.exit_code == 0, res.output
    assert f"suggested topic map: {skel}" in res.output
    assert tomllib.loads(skel.read_text())["action"]["topic"] == CMD
    res = CliRunner().invoke(app, ["inspect", str(a), "--suggest-map", str(skel)])
    assert res.exit_code == 1 and "map.toml: already exists" in str(res.exception)


def test_inspect_bad_input_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "x.bag"
    bad.write_bytes(b"#ROSBAG V2.0\n" + b"\xff" * 40)
    with pytest.raises(SystemExit) as exit_:
        main(["inspect", str(bad)])
    assert exit_.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"dockrl: error: {bad}: not a readable ROS 1 bag")


def test_inspect_flags_a_big_endian_cdr_header(tmp_path: Path) -> None:
    pj = write_float64(tmp_path / "pj.mcap", {"/good": [0.0, 3.3], "/ok": [1.0]})
    le = write_float64(tmp_path / "le.mcap", {"/ok": [1.0]}, header=bytes([0, 1, 0, 0]))
    res = CliRunner().invoke(app, ["inspect", str(pj)], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    rows = {line.split()[0]: line for line in res.output.splitlines()[2:4]}
    assert "cdr (CDR_BE, big-endian)" in rows["/good"]
    assert res.output.splitlines()[-1] == (
        "  note: /good, /ok: the CDR header says big-endian (rare in ROS 2); if the decoded "
        "values look wrong, list it in the topic map's cdr_little_endian"
    )
    res = CliRunner().invoke(app, ["inspect", str(pj), str(le), "--json"], catch_exceptions=False)
    out = json.loads(res.output)
    assert [t["cdr_header"] for t in out["inputs"][0]["topics"]] == ["CDR_BE", "CDR_BE"]
    assert {t["topic"]: t["cdr_header"] for t in out["topics"]} == {
        "/good": "CDR_BE",
        "/ok": "CDR_BE|CDR_LE",
    }
    res = CliRunner().invoke(app, ["inspect", str(le)], catch_exceptions=False)
    assert "big-endian" not in res.output and "note:" not in res.output

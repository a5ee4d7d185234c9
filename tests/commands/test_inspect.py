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


def test_inspect_on_error_skip_goes_on_past_a_bad_bag(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = write_ros1(tmp_path / "a.bag", turtle_messages(1.0))
    bad = tmp_path / "b.bag"
    bad.write_bytes(b"#ROSBAG V2.0\n" + b"\xff" * 40)
    with pytest.raises(SystemExit) as exit_:
        main(["inspect", str(tmp_path)])
    assert exit_.value.code == 1 and "Traceback" not in capsys.readouterr().err
    skel = tmp_path / "m.toml"
    main(["inspect", str(tmp_path), "--on-error", "skip", "--suggest-map", str(skel)])
    out, err = capsys.readouterr()
    assert out.splitlines()[0].startswith(f"{good}  (ros1, ")
    lines = err.splitlines()
    assert lines[0].startswith(f"warning: skipped: {bad}: not a readable ROS 1 bag")
    assert str(bad) not in skel.read_text()
    bad2 = tmp_path / "only" / "c.bag"
    bad2.parent.mkdir()
    bad2.write_bytes(bad.read_bytes())
    with pytest.raises(SystemExit):
        main(["inspect", str(bad2.parent), "--on-error", "skip"])
    assert capsys.readouterr().err.splitlines()[-1] == (
        f"dockrl: error: {bad2.parent}: no input could be read (every one was skipped)"
    )


def test_inspect_asked_topics_fix_the_roles(tmp_path: Path) -> None:
    bag = write_ros1(tmp_path / "a.bag", turtle_messages(1.0))
    skel = tmp_path / "m.toml"
    argv = ["inspect", str(bag), "--suggest-map", str(skel), "--action-topic", POSE]
    res = CliRunner().invoke(app, [*argv, "--state-topic", POSE], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    data = tomllib.loads(skel.read_text())
    assert data["state"]["topic"] == data["action"]["topic"] == POSE

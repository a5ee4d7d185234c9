"""Ingest warns when a valid map makes an implausible dataset: one ``warning:`` line per
finding on stderr, and the same text in the ingest report (recordings/plausible.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dockrl.cli import main
from dockrl.datasets.recordings.plausible import implausible, map_warnings
from dockrl.datasets.recordings.topic_map import parse_topic_map
from tests.datasets.recordings.test_suggest_table import bimanual, twist_odometry

FOLLOWER = "/left_follower/joint_states"
BY_NAME = 'field = "position"\nby_name = "name"\nnames = ["shoulder", "elbow"]'


def _map(tmp_path: Path, clock: str, action: str) -> Path:
    text = f"""
fps = 100
task = "t"
[clock]
topic = "{clock}"
[state]
topic = "{FOLLOWER}"
{BY_NAME}
max_age = 1.0
[action]
{action}
vector = true
max_age = 1.0
"""
    (tmp_path / "m.toml").write_text(text)
    return tmp_path / "m.toml"


def _ingest(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[dict, list[str]]:
    main([*argv, "--workers", "0", "--video-codec", "libx264"])
    err = capsys.readouterr().err
    out = Path(argv[argv.index("--out") + 1])
    report = json.loads(out.with_name(f"{out.name}.ingest-report.json").read_text())
    return report, [ln for ln in err.splitlines() if ln.startswith("warning: ")]


def test_a_one_message_clock_is_named_with_its_count(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rec = bimanual(tmp_path / "rec.mcap")
    action = f'topic = "/left_leader/joint_states"\n{BY_NAME}'
    tmap = _map(tmp_path, "/camera_info", action)
    report, warnings = _ingest(
        ["ingest", str(rec), "--topic-map", str(tmap), "--out", str(tmp_path / "ds")], capsys
    )
    want = f"1 frame from 200 messages of {FOLLOWER}: the clock topic /camera_info has 1 message"
    assert report["files"][0]["checks"] == [want]
    assert want in report["files"][0]["warnings"]
    assert warnings == [f"warning: {rec}: {want}"]


def test_a_constant_action_and_the_same_fields_are_flagged(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rec = bimanual(tmp_path / "rec.mcap")
    # the gripper of the leader never moves; then the state's own fields as the action
    gripper = 'topic = "/left_leader/joint_states"\nfield = "position"\nby_name = "name"\n'
    gripper += 'names = ["gripper"]'
    tmap = _map(tmp_path, FOLLOWER, gripper)
    report, warnings = _ingest(
        ["ingest", str(rec), "--topic-map", str(tmap), "--out", str(tmp_path / "a")], capsys
    )
    frames = report["summary"]["frames"]
    want = (
        f"episode 0: the action is constant over all {frames} frames (gripper=0.5): "
        "is the action topic a command?"
    )
    assert report["files"][0]["checks"] == [want] and report["warnings"] == []
    assert warnings == [f"warning: {rec}: {want}"]
    same = _map(tmp_path, FOLLOWER, f'topic = "{FOLLOWER}"\n{BY_NAME}')
    report, warnings = _ingest(
        ["ingest", str(rec), "--topic-map", str(same), "--out", str(tmp_path / "b")], capsys
    )
    assert report["warnings"] == [
        f"{same}: state and action read the same fields ({FOLLOWER} position[shoulder], "
        f"{FOLLOWER} position[elbow]): the action repeats the state (map the command topic "
        "as the action)"
    ]
    assert warnings == [f"warning: {w}" for w in report["warnings"]]
    assert implausible(report) == report["warnings"]


def test_a_plausible_ingest_has_no_warning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rec = twist_odometry(tmp_path / "rec.mcap")
    text = """
fps = 30
task = "t"
[clock]
topic = "/odom"
[state]
topic = "/odom"
fields = ["pose.pose.position.x"]
[action]
topic = "/cmd_vel"
fields = ["linear.x", "angular.x"]
max_age = 0.5
"""
    (tmp_path / "m.toml").write_text(text)
    report, warnings = _ingest(
        ["ingest", str(rec), "--topic-map", str(tmp_path / "m.toml"), "--out", str(tmp_path / "d")],
        capsys,
    )
    assert warnings == [] and implausible(report) == []


def test_map_warnings_compare_topic_and_field() -> None:
    base = {"fps": 1, "task": "t", "clock": {"topic": "/a"}}
    state = {"topic": "/a", "fields": ["x", "y"]}
    other = parse_topic_map({**base, "state": state, "action": {"topic": "/b", "fields": ["x"]}})
    assert map_warnings(other) == []
    same = parse_topic_map({**base, "state": state, "action": {"topic": "/a", "fields": ["y"]}})
    assert map_warnings(same) == [
        "<topic map>: state and action read the same fields (/a y): the action repeats the "
        "state (map the command topic as the action)"
    ]

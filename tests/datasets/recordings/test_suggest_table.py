"""The suggested map on the common tele-operation shapes: recordings -> expected choices.

Each recording is a JSON MCAP (``tests/mcap_builders.py``) named and typed as
the real ones are (leader/follower arms, a lone JointState, Twist + Odometry,
a controller state with desired and actual, a PR2-like bag with pressure
sensors, text). Every suggested map must also ingest as written. And over the
whole real corpus ``dockrl inspect --suggest-map`` never prints a traceback.
"""

from __future__ import annotations

import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from dockrl.cli import main
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.recordings.inspect import summarize
from dockrl.datasets.recordings.model import find_recordings
from dockrl.datasets.recordings.suggest import suggest_map
from dockrl.errors import SourceError
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from tests.mcap_builders import Msg, write_json

T0 = 1_700_000_000_000_000_000
MS = 1_000_000
JOINTS = ["shoulder", "elbow", "gripper"]


def _joint_state(k: int, off: float) -> dict[str, Any]:
    return {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
        "name": JOINTS,
        "position": [off + 0.01 * k, off - 0.02 * k, 0.5],
        "velocity": [0.1, -0.2, 0.0],
        "effort": [],
    }


def _series(
    topic: str, n: int, period_ms: float, payload: Callable[[int], dict[str, Any]], start: int = 0
) -> list[Msg]:
    return [
        Msg(topic, T0 + start + round(k * period_ms * MS), "dict", payload(k)) for k in range(n)
    ]


def _write(path: Path, msgs: list[Msg], types: dict[str, str]) -> Path:
    return write_json(path, sorted(msgs, key=lambda m: m.log_time), schema_names=types)


JS = "sensor_msgs/msg/JointState"


def bimanual(path: Path) -> Path:
    msgs, types = [], {}
    for i, side in enumerate(("left", "right")):
        for role, off in (("leader", 1.0), ("follower", 2.0)):
            topic = f"/{side}_{role}/joint_states"
            msgs += _series(topic, 200, 10, lambda k, o=off + i: _joint_state(k, o), start=i + 1)
            types[topic] = JS
    info = {"height": 480, "width": 640, "k": [500.0, 0, 320, 0, 500, 240, 0, 0, 1], "d": []}
    msgs += _series("/camera_info", 1, 10, lambda k: info, start=500 * MS)
    types["/camera_info"] = "sensor_msgs/msg/CameraInfo"
    return _write(path, msgs, types)


def joint_state_only(path: Path) -> Path:
    msgs = _series("/joint_states", 100, 10, lambda k: _joint_state(k, 0.0))
    return _write(path, msgs, {"/joint_states": JS})


def _vec(x: float, y: float = 0.0, z: float = 0.0) -> dict[str, float]:
    return {"x": x, "y": y, "z": z}


def twist_odometry(path: Path) -> Path:
    def odom(k: int) -> dict[str, Any]:
        pose = {"position": _vec(0.01 * k), "orientation": {"x": 0, "y": 0, "z": 0, "w": 1.0}}
        twist = {"linear": _vec(0.3), "angular": _vec(0, 0, 0.1)}
        return {"pose": {"pose": pose}, "twist": {"twist": twist}}

    msgs = _series("/odom", 90, 33.3, odom)
    msgs += _series(
        "/cmd_vel", 30, 100, lambda k: {"linear": _vec(0.3 + 0.01 * k), "angular": _vec(0.1)}, 5
    )
    return _write(
        path, msgs, {"/odom": "nav_msgs/msg/Odometry", "/cmd_vel": "geometry_msgs/msg/Twist"}
    )


def controller_state(path: Path) -> Path:
    def point(k: int, off: float) -> dict[str, Any]:
        return {"positions": [off + 0.01 * k] * 3, "velocities": [0.1] * 3}

    def state(k: int) -> dict[str, Any]:
        return {
            "joint_names": JOINTS,
            "desired": point(k, 1.0),
            "actual": point(k, 2.0),
            "error": point(k, -1.0),
        }

    msgs = _series("/arm_controller/state", 100, 20, state)
    return _write(
        path, msgs, {"/arm_controller/state": "control_msgs/msg/JointTrajectoryControllerState"}
    )


def pr2_like(path: Path) -> Path:
    def pressure(k: int) -> dict[str, Any]:
        return {"l_finger_tip": [k % 7] * 22, "r_finger_tip": [k % 5] * 22}

    msgs = _series("/pressure/l_gripper_motor", 250, 40, pressure)
    msgs += _series("/joint_states", 1000, 10, lambda k: _joint_state(k, 0.0))
    msgs += _series("/base_controller/command", 100, 100, lambda k: {"linear": _vec(0.1)}, 3)
    types = {
        "/pressure/l_gripper_motor": "pr2_msgs/msg/PressureState",
        "/joint_states": JS,
        "/base_controller/command": "geometry_msgs/msg/Twist",
    }
    return _write(path, msgs, types)


def mostly_text(path: Path) -> Path:
    msgs = _series("/rosout", 300, 10, lambda k: {"msg": f"line {k}", "name": "node"})
    msgs += _series("/chatter", 100, 30, lambda k: {"data": f"hello {k}"})
    msgs += _series("/battery", 20, 500, lambda k: {"voltage": 12.0 - 0.01 * k, "percentage": 0.9})
    types = {
        "/rosout": "rcl_interfaces/msg/Log",
        "/chatter": "std_msgs/msg/String",
        "/battery": "sensor_msgs/msg/BatteryState",
    }
    return _write(path, msgs, types)


def text_only(path: Path) -> Path:
    msgs = _series("/chatter", 50, 30, lambda k: {"data": f"hello {k}"})
    msgs += _series("/rosout", 50, 30, lambda k: {"msg": "x", "name": "n"})
    return _write(
        path, msgs, {"/chatter": "std_msgs/msg/String", "/rosout": "rcl_interfaces/msg/Log"}
    )


def _topics(table: dict[str, Any]) -> list[str]:
    return [s["topic"] for s in table["sources"]] if "sources" in table else [table["topic"]]


#: recording -> (state topics, state field, action topics, action field, clock topic)
TABLE: dict[str, tuple[Callable[[Path], Path], list[str], str, list[str], str, str]] = {
    "leader/follower": (
        bimanual,
        ["/left_follower/joint_states", "/right_follower/joint_states"],
        "position",
        ["/left_leader/joint_states", "/right_leader/joint_states"],
        "position",
        "/left_leader/joint_states",
    ),
    "JointState only": (
        joint_state_only,
        ["/joint_states"],
        "position",
        ["/joint_states"],
        "velocity",
        "/joint_states",
    ),
    "Twist + Odometry": (twist_odometry, ["/odom"], "fields", ["/cmd_vel"], "fields", "/odom"),
    "desired and actual": (
        controller_state,
        ["/arm_controller/state"],
        "actual.positions",
        ["/arm_controller/state"],
        "desired.velocities",
        "/arm_controller/state",
    ),
    "PR2-like": (
        pr2_like,
        ["/joint_states"],
        "position",
        ["/base_controller/command"],
        "fields",
        "/joint_states",
    ),
}


def _field(table: dict[str, Any]) -> str:
    first = table["sources"][0] if "sources" in table else table
    return "fields" if "fields" in first else str(first["field"])


@pytest.mark.parametrize("label", sorted(TABLE))
def test_suggested_choices(tmp_path: Path, label: str) -> None:
    build, states, state_field, actions, action_field, clock = TABLE[label]
    path = build(tmp_path / "rec.mcap")
    text = suggest_map([path], [summarize(path)])
    data = tomllib.loads(text)
    assert _topics(data["state"]) == states, text
    assert _field(data["state"]) == state_field, text
    assert _topics(data["action"]) == actions, text
    assert _field(data["action"]) == action_field, text
    assert data["clock"]["topic"] == clock, text
    for section in ("[clock]", "[state]", "[action]"):
        line = next(ln for ln in text.splitlines() if ln.startswith(section))
        after = text.split(line, 1)[1]
        assert "# GUESS" in line or "# GUESS" in after.split("\n[", 1)[0], section
    (tmp_path / "m.toml").write_text(text)
    res = ingest([path], tmp_path / "m.toml", tmp_path / "ds", IngestOptions(workers=0))
    assert DatasetReader(res.output).num_frames > 10  # never a handful of frames


def test_leader_follower_sources_are_prefixed_apart(tmp_path: Path) -> None:
    path = bimanual(tmp_path / "rec.mcap")
    data = tomllib.loads(suggest_map([path], [summarize(path)]))
    assert [s["prefix"] for s in data["state"]["sources"]] == ["left_", "right_"]
    assert [s["prefix"] for s in data["action"]["sources"]] == ["left_", "right_"]
    (tmp_path / "m.toml").write_text(suggest_map([path], [summarize(path)]))
    res = ingest([path], tmp_path / "m.toml", tmp_path / "ds", IngestOptions(workers=0))
    names = DatasetReader(res.output).info.features["observation.state"].names
    assert names == [f"{s}_{j}" for s in ("left", "right") for j in JOINTS]


def test_camera_info_never_clocks_and_never_maps(tmp_path: Path) -> None:
    path = bimanual(tmp_path / "rec.mcap")
    text = suggest_map([path], [summarize(path)])
    assert "/camera_info" not in "".join(ln for ln in text.splitlines() if not ln.startswith("#"))


def test_asked_topics_win_and_may_be_one(tmp_path: Path) -> None:
    path = twist_odometry(tmp_path / "rec.mcap")
    data = tomllib.loads(
        suggest_map([path], [summarize(path)], state_topic="/cmd_vel", action_topic="/cmd_vel")
    )
    assert data["state"]["topic"] == data["action"]["topic"] == "/cmd_vel"


def test_mostly_text_bag_suggests_without_crashing(tmp_path: Path) -> None:
    path = mostly_text(tmp_path / "rec.mcap")
    text = suggest_map([path], [summarize(path)])
    data = tomllib.loads(text)
    assert data["state"]["topic"] == data["action"]["topic"] == "/battery"  # nothing else numeric
    assert "no command topic found: the state topic's own values (same topic" in text
    (tmp_path / "m.toml").write_text(text)
    assert (
        ingest([path], tmp_path / "m.toml", tmp_path / "ds", IngestOptions(workers=0)).summary[
            "frames"
        ]
        == 20
    )


def test_text_only_bag_is_a_one_line_error(tmp_path: Path) -> None:
    path = text_only(tmp_path / "rec.mcap")
    with pytest.raises(SourceError, match=r"rec\.mcap: no decodable topic with numeric fields"):
        suggest_map([path], [summarize(path)])


#: corpus inputs without a suggested map, and why (one line each)
NO_MAP = {
    "corrupt-mcap-keelson-klog/2024-05-15.mcap": "not an MCAP file",
    "other-mcap-datatamer/test_sample_0_7.mcap": "no decodable topic with numeric fields",
    "protobuf-mcap-keelson-ais/test.mcap": "no decodable topic with numeric fields",  # bytes
    "ros1-bag-evo-tf/tf_example.bag": "no decodable topic with numeric fields",  # TF lists
    "ros2-db3-evo-tf": "no decodable topic with numeric fields",
    "ros2-db3-rosbag2-talker": "no decodable topic with numeric fields",  # text only
    "ros2-mcap-nosummary-image/sample.mcap": "no decodable topic with numeric fields",
    "ros2-mcap-plotjuggler-tests/test_embedded_timestamp.mcap": "no decodable topic",
    "ros2-mcap-plotjuggler-tests/test_large_arrays.mcap": "no decodable topic",  # 1000-long
}


def test_no_traceback_over_the_whole_corpus(
    corpus: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    inputs = find_recordings([corpus])
    failed = {}
    for i, path in enumerate(inputs):
        out = tmp_path / f"m{i}.toml"
        try:
            main(["inspect", str(path), "--suggest-map", str(out)])
            code = 0
        except SystemExit as exit_:
            code = int(exit_.code or 0)
        err = capsys.readouterr().err
        assert "Traceback" not in err, (path, err)
        if code:
            assert len(err.strip().splitlines()) == 1 and err.startswith("dockrl: error: "), err
            failed[str(path.relative_to(corpus))] = err
        else:
            data = tomllib.loads(out.read_text())
            clock = data["clock"]["topic"]
            counts = {t.topic: t.count for t in summarize(path).topics}
            assert counts[clock] >= 10 or max(counts.values()) < 10, (path, clock)
    assert sorted(failed) == sorted(NO_MAP)
    for rel, why in NO_MAP.items():
        assert why in failed[rel], failed[rel]

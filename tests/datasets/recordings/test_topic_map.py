"""Tests of dockrl.datasets.recordings.topic_map: parsing and one error per bad key."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import pytest

from dockrl.datasets.recordings.topic_map import load_topic_map, parse_topic_map
from dockrl.errors import TopicMapError
from tests.mcap_builders import topic_map_toml

FULL = """
fps = 10
task = "dock forward"
robot_type = "nao"
[episodes]
split = "marker"
topic = "/episode"
[clock]
topic = "/teleop/action"
[state]
topic = "/perception/state"
fields = ["pose.d", "phi", "alpha"]
max_age = 0.5
[action]
topic = "/teleop/action"
field = "data"
names = ["F", "B", "L", "R", "TL", "TR"]
[cameras.head]
topic = "/camera/head/image_raw"
max_age = 0.2
[reward]
topic = "/reward"
[success]
topic = "/docked"
field = "data"
"""


def base() -> dict[str, Any]:
    return tomllib.loads(topic_map_toml("ros2"))


def test_full_map_parses_every_section() -> None:
    tm = parse_topic_map(tomllib.loads(FULL), "m.toml")
    assert tm.fps == 10 and tm.task == "dock forward" and tm.robot_type == "nao"
    assert (tm.split, tm.marker_topic) == ("marker", "/episode")
    assert tm.clock_topic == "/teleop/action" and tm.rate_hz is None and tm.action_is_clock
    assert tm.state.names == ("d", "phi", "alpha")
    assert tm.state.fields == ("pose.d", "phi", "alpha")
    assert tm.state.max_age_ns == 500_000_000
    assert tm.action.names[4] == "TL" and not tm.action.vector
    assert [(c.name, c.topic, c.max_age_ns, c.key) for c in tm.cameras] == [
        ("head", "/camera/head/image_raw", 200_000_000, "observation.images.head")
    ]
    assert tm.reward is not None and (tm.reward.topic, tm.reward.field) == ("/reward", "data")
    assert tm.success is not None and tm.success.topic == "/docked"
    assert tm.topics() == {
        "/episode",
        "/teleop/action",
        "/perception/state",
        "/camera/head/image_raw",
        "/reward",
        "/docked",
    }
    assert tm.to_dict()["state"]["max_age"] == 0.5


def test_vector_state_rate_clock_and_task_topic() -> None:
    data = base()
    data["clock"] = {"rate_hz": 30}
    data["state"] = {"topic": "/s", "field": "data", "names": ["x", "y"], "allow_nan": True}
    data["task"] = {"topic": "/task"}
    data["action"]["vector"] = True
    tm = parse_topic_map(data)
    assert tm.rate_hz == 30.0 and tm.clock_topic is None and not tm.action_is_clock
    assert tm.state.field == "data" and tm.state.names == ("x", "y") and tm.state.allow_nan
    assert tm.task is None and tm.task_source is not None and tm.task_source.field == "data"
    assert tm.action.vector and tm.action.max_age_ns == 1_000_000_000
    assert "/task" in tm.topics()


def test_scalar_vector_action_is_named_by_its_field_path() -> None:
    d = base()
    d["action"] = {"topic": "/c", "field": "twist.linear.x", "vector": True}
    assert parse_topic_map(d).action.names == ("twist.linear.x",)
    d["action"] = {"topic": "/c", "vector": True}  # the default field
    assert parse_topic_map(d).action.names == ("data",)


def test_prefix_and_rename_name_two_identical_sources() -> None:
    d = base()
    arm = {"field": "position", "by_name": "name", "names": ["shoulder", "elbow"]}
    d["state"] = {
        "sources": [
            {"topic": "/left/joints", "prefix": "left_", **arm},
            {"topic": "/right/joints", "rename": {"elbow": "r_elbow"}, "prefix": "r_", **arm},
        ]
    }
    tm = parse_topic_map(d)
    assert tm.state.names == ("left_shoulder", "left_elbow", "r_shoulder", "r_r_elbow")
    assert [p.lookup for p in tm.state.parts] == [("shoulder", "elbow")] * 2
    d["state"] = {"topic": "/s", "fields": ["pose.d", "phi"], "rename": {"d": "dist"}}
    assert parse_topic_map(d).state.names == ("dist", "phi")
    assert parse_topic_map(d).state.parts[0].lookup is None  # fields: nothing looked up


def test_load_topic_map_from_file(tmp_path: Path) -> None:
    p = tmp_path / "m.toml"
    p.write_text(FULL)
    tm = load_topic_map(p)
    assert tm.source == str(p) and tm.split == "marker"


def _edit(fn: Any) -> dict[str, Any]:
    data = base()
    fn(data)
    return data


BAD: list[tuple[str, Any, str]] = [
    ("no fps", lambda d: d.pop("fps"), r"m\.toml: fps: missing"),
    ("fps float", lambda d: d.update(fps=2.5), r"fps: expected int"),
    ("fps zero", lambda d: d.update(fps=0), r"fps: must be in 1\.\.1000"),
    ("unknown key", lambda d: d.update(colour=1), r"colour: unknown key"),
    ("no task", lambda d: d.pop("task"), r"task: missing"),
    ("empty task", lambda d: d.update(task=""), r"task: empty task string"),
    ("no clock", lambda d: d.pop("clock"), r"clock: missing"),
    ("both clocks", lambda d: d["clock"].update(rate_hz=10), r"clock: give exactly one"),
    ("bad rate", lambda d: d.update(clock={"rate_hz": -1}), r"clock\.rate_hz: must be in"),
    ("no state", lambda d: d.pop("state"), r"state: missing"),
    ("no action", lambda d: d.pop("action"), r"action: missing"),
    ("state both", lambda d: d["state"].update(field="data"), r"state: give exactly one"),
    ("state names count", lambda d: d["state"].update(names=["a"]), r"state\.names: expected 3"),
    ("dup fields", lambda d: d["state"].update(fields=["a.x", "a.x"]), r"state\.fields: duplicate"),
    ("empty names", lambda d: d["action"].update(names=[]), r"action\.names: expected a non"),
    ("dup names", lambda d: d["action"].update(names=["F", "F"]), r"action\.names: duplicate"),
    ("neg age", lambda d: d["state"].update(max_age=-1), r"state\.max_age: must be >= 0"),
    ("state topic", lambda d: d["state"].update(topic=""), r"state\.topic: empty topic"),
    ("action no topic", lambda d: d["action"].pop("topic"), r"action\.topic: missing"),
    ("bad split", lambda d: d.update(episodes={"split": "day"}), r"episodes\.split: expected"),
    ("marker no topic", lambda d: d.update(episodes={"split": "marker"}), r"episodes\.topic: m"),
    (
        "file with topic",
        lambda d: d.update(episodes={"split": "file", "topic": "/e"}),
        r"episodes\.topic: only with",
    ),
    ("camera name", lambda d: d.update(cameras={"a b": {"topic": "/c"}}), r"cameras\.a b: cam"),
    ("camera key", lambda d: d["cameras"]["head"].update(fps=3), r"cameras\.head\.fps: unknown"),
    ("cameras type", lambda d: d.update(cameras=3), r"cameras: expected a table"),
    ("reward table", lambda d: d.update(reward="x"), r"reward: expected a table"),
    ("bool as int", lambda d: d.update(fps=True), r"fps: expected int"),
    ("ros_distro", lambda d: d.update(ros_distro="hardy"), r"ros_distro: expected one of"),
    ("typestore_types str", lambda d: d.update(typestore_types="a/B"), r"typestore_types: expec"),
    (
        "typestore_types name",
        lambda d: d.update(typestore_types=["std_msgs/msg/String", "String"]),
        r"typestore_types: expected ROS 2 message type names like 'pkg/msg/Type', got 'String'",
    ),
    (
        "action fields vector false",
        lambda d: d.update(action={"topic": "/c", "fields": ["linear.x"], "vector": False}),
        r"action\.vector: `fields` make a vector action",
    ),
    (
        "action fields and field",
        lambda d: d.update(action={"topic": "/c", "fields": ["a"], "field": "b"}),
        r"action: give exactly one of `fields` or `field`",
    ),
    (
        "action fields names count",
        lambda d: d.update(action={"topic": "/c", "fields": ["a", "b"], "names": ["x"]}),
        r"action\.names: expected 2 names",
    ),
    (
        "vector by_name without names",
        lambda d: d.update(action={"topic": "/c", "field": "v", "by_name": "name", "vector": True}),
        r"action\.names: missing",
    ),
    (
        "rename of an unknown component",
        lambda d: d["state"].update(rename={"q": "r"}),
        r"state\.rename\.q: no component 'q' \(names: \['d', 'phi', 'alpha'\]\)",
    ),
    (
        "rename to a non-string",
        lambda d: d["state"].update(rename={"d": 3}),
        r"state\.rename\.d: expected a non-empty string, got 3",
    ),
    (
        "rename not a table",
        lambda d: d["state"].update(rename=["d"]),
        r"state\.rename: expected a table",
    ),
    (
        "rename makes a duplicate",
        lambda d: d["state"].update(rename={"d": "phi"}),
        r"state\.rename: component names \['phi'\] appear twice after rename",
    ),
    (
        "prefix not a string",
        lambda d: d["state"].update(prefix=1),
        r"state\.prefix: expected str, got 1",
    ),
    (
        "prefix on a discrete action",
        lambda d: d["action"].update(prefix="left_"),
        r"action\.prefix: only for a vector action",
    ),
    (
        "by_name with fields",
        lambda d: d["state"].update(by_name="name"),
        r"state\.by_name: only with `field`",
    ),
    (
        "by_name discrete action",
        lambda d: d["action"].update(by_name="name"),
        r"action\.by_name: only for a vector action",
    ),
    (
        "sources and topic",
        lambda d: d["state"].update(sources=[{"topic": "/a", "fields": ["x"]}]),
        r"state\.(fields|topic|max_age): not with `sources`",
    ),
    (
        "sources empty",
        lambda d: d.update(state={"sources": []}),
        r"state\.sources: expected a non-empty list",
    ),
    (
        "source bad key",
        lambda d: d.update(state={"sources": [{"topic": "/a", "fields": ["x"], "hz": 1}]}),
        r"state\.sources\[0\]\.hz: unknown key",
    ),
    (
        "sources duplicate names",
        lambda d: d.update(
            state={"sources": [{"topic": "/a", "fields": ["x"]}, {"topic": "/b", "fields": ["x"]}]}
        ),
        r"state\.sources: component names \['x'\] appear twice",
    ),
    (
        "cdr_little_endian unmapped",
        lambda d: d.update(cdr_little_endian=["/perception/state", "/nope"]),
        r"^m\.toml: cdr_little_endian: topic '/nope' is not mapped \(mapped topics: \[",
    ),
    (
        "cdr_little_endian str",
        lambda d: d.update(cdr_little_endian="/perception/state"),
        r"cdr_little_endian: expected list",
    ),
    (
        "cdr_little_endian dup",
        lambda d: d.update(cdr_little_endian=["/docked", "/docked"]),
        r"cdr_little_endian: duplicate names",
    ),
    (
        "cdr_little_endian not names",
        lambda d: d.update(cdr_little_endian=["/docked", 3]),
        r"cdr_little_endian: expected a non-empty list of strings",
    ),
    (
        "commands without names",
        lambda d: d["action"].update(commands={n: [1.0] for n in d["action"]["names"]}),
        r"action\.command_names: missing",
    ),
    (
        "command_names without commands",
        lambda d: d["action"].update(command_names=["f"]),
        r"action\.command_names: only with `commands`",
    ),
    (
        "commands miss a label",
        lambda d: d["action"].update(commands={"F": [1.0]}, command_names=["f"]),
        r"action\.commands: needs one vector per label",
    ),
    (
        "command of the wrong length",
        lambda d: d["action"].update(
            commands={n: [1.0, 2.0] for n in d["action"]["names"]}, command_names=["f"]
        ),
        r"action\.commands\.\w+: expected 1 finite numbers",
    ),
    (
        "commands on a vector action",
        lambda d: d["action"].update(vector=True, commands={}, command_names=["f"]),
        r"action\.commands: only for a label action",
    ),
    (
        "environment_state not a bool",
        lambda d: d.update(environment_state="yes"),
        r"environment_state: expected bool",
    ),
    (
        "clock_reset with topic",
        lambda d: d.update(episodes={"split": "clock_reset", "topic": "/e"}),
        r"episodes\.topic: only with",
    ),
]


@pytest.mark.parametrize(("label", "edit", "match"), BAD, ids=[b[0] for b in BAD])
def test_bad_topic_maps_name_the_key(label: str, edit: Any, match: str) -> None:
    with pytest.raises(TopicMapError, match=match):
        parse_topic_map(_edit(edit), "m.toml")


def test_label_commands_make_the_action_vector() -> None:
    d = base()
    names = d["action"]["names"]
    d["action"].update(
        commands={n: [float(i), -float(i)] for i, n in enumerate(names)},
        command_names=["a", "b"],
    )
    d["environment_state"] = True
    tm = parse_topic_map(d, "m.toml")
    assert tm.action.vector_names == ("a", "b") and tm.environment_state
    assert tm.action.command_table()[2] == (2.0, -2.0)
    plain = parse_topic_map(base(), "m.toml").action  # no commands: one-hot vectors
    assert plain.vector_names == plain.names and not parse_topic_map(base()).environment_state
    assert plain.command_table()[1] == tuple(1.0 if j == 1 else 0.0 for j in range(len(names)))


def test_load_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(TopicMapError, match=r"nope\.toml: no such topic map file"):
        load_topic_map(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("fps = = 3")
    with pytest.raises(TopicMapError, match=r"bad\.toml: not valid TOML"):
        load_topic_map(bad)
    not_text = tmp_path / "bin.toml"
    not_text.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(TopicMapError, match=r"bin\.toml: cannot read the topic map file"):
        load_topic_map(not_text)


def test_real_log_keys_parse() -> None:
    data = base()
    data["episodes"] = {"split": "clock_reset"}
    data["ros_distro"] = "jazzy"
    data["typestore_types"] = ["rcl_interfaces/msg/Log", "std_msgs/String"]
    data["action"] = {"topic": "/cmd_vel", "fields": ["linear.x", "angular.z"]}
    data["state"] = {
        "allow_nan": True,
        "sources": [
            {"topic": "/joints", "field": "position", "by_name": "name", "names": ["wrist"]},
            {"topic": "/odom", "fields": ["pose.pose.position.x"], "max_age": 0.2},
        ],
    }
    tm = parse_topic_map(data, "m.toml")
    assert tm.split == "clock_reset" and tm.order == "file" and tm.ros_distro == "jazzy"
    assert tm.typestore_types == ("rcl_interfaces/msg/Log", "std_msgs/String")
    assert parse_topic_map(base()).typestore_types == ()
    assert tm.action.vector and tm.action.names == ("linear.x", "angular.z")
    assert tm.state.names == ("wrist", "x") and tm.state.allow_nan
    assert tm.state.parts[0].by_name == "name" and tm.state.parts[1].max_age_ns == 200_000_000
    assert {"/joints", "/odom", "/cmd_vel"} <= tm.topics()
    data["action"] = {"topic": "/cmd_vel", "fields": ["linear.x"], "names": ["v"]}
    assert parse_topic_map(data).action.names == ("v",)
    assert parse_topic_map(base()).order == "log_time"
    data["state"] = {"topic": "/odom", "fields": ["p.x", "q.x", "q.w"]}  # last parts collide
    assert parse_topic_map(data).state.names == ("p.x", "q.x", "q.w")


def test_cdr_little_endian_lists_mapped_topics() -> None:
    assert parse_topic_map(base()).cdr_little_endian == ()
    assert parse_topic_map(_edit(lambda d: d.update(cdr_little_endian=[]))).cdr_little_endian == ()
    data = _edit(lambda d: d.update(cdr_little_endian=["/teleop/action", "/docked"]))
    tm = parse_topic_map(data, "m.toml")
    assert tm.cdr_little_endian == ("/teleop/action", "/docked")
    assert tm.to_dict()["cdr_little_endian"] == ["/teleop/action", "/docked"]  # kept in the sidecar

"""Tests of dockrl.datasets.recordings.model: inputs, messages, topic checks."""

from __future__ import annotations

from pathlib import Path

import pytest

from dockrl.datasets.recordings.model import (
    SourceMessage,
    find_recordings,
    require_cdr,
    require_topics,
)
from dockrl.datasets.recordings.open import open_recording
from dockrl.errors import BagFormatError, SourceError, TopicMapError
from tests.mcap_builders import TOPICS, docking_messages, write_float64, write_json
from tests.ros_builders import CMD, POSE, turtle_messages, write_ros1, write_rosbag2


def test_a_bag_directory_is_one_input(tmp_path: Path) -> None:
    root = tmp_path / "data"
    (root / "day1").mkdir(parents=True)
    bag = write_rosbag2(root / "day1" / "run.mcap", turtle_messages(0.2))  # holds a .db3
    ros1 = write_ros1(root / "day1" / "a.bag", turtle_messages(0.2))
    mcap = write_json(root / "b.mcap", docking_messages(1))
    (root / "notes.txt").write_text("x")
    assert find_recordings([root]) == [mcap, ros1, bag]
    assert find_recordings([bag]) == [bag]
    with pytest.raises(SourceError, match=r"run\.mcap: given more than once"):
        find_recordings([root, bag])


def test_symlinked_directories_are_followed_and_loops_searched_once(tmp_path: Path) -> None:
    elsewhere = tmp_path / "elsewhere"
    (elsewhere / "deep").mkdir(parents=True)
    ros1 = write_ros1(elsewhere / "deep" / "a.bag", turtle_messages(0.2))
    bag = write_rosbag2(elsewhere / "bagdir", turtle_messages(0.2))
    root = tmp_path / "data"
    (root / "sub").mkdir(parents=True)
    (root / "linked").symlink_to(elsewhere, target_is_directory=True)
    (root / "sub" / "up").symlink_to(root, target_is_directory=True)  # a loop
    (root / "again").symlink_to(elsewhere, target_is_directory=True)  # a second link
    found = find_recordings([root])
    assert found == [root / "again" / "bagdir", root / "again" / "deep" / "a.bag"]
    assert {p.resolve() for p in found} == {bag.resolve(), ros1.resolve()}
    lone = tmp_path / "only-link"
    lone.mkdir()
    (lone / "l").symlink_to(elsewhere / "deep", target_is_directory=True)
    assert find_recordings([lone]) == [lone / "l" / "a.bag"]
    (tmp_path / "loop").mkdir()
    (tmp_path / "loop" / "self").symlink_to(tmp_path / "loop", target_is_directory=True)
    with pytest.raises(SourceError, match=r"loop: directory holds no recording"):
        find_recordings([tmp_path / "loop"])


def test_decode_errors_name_topic_and_time() -> None:
    def broken(data: bytes) -> object:
        raise ValueError("short buffer")

    msg = SourceMessage("r.bag", "/x", 42, b"", broken, BagFormatError)
    with pytest.raises(BagFormatError, match=r"r\.bag: topic /x: cannot decode the message at "):
        msg.decode()


def test_require_topics_names_missing_and_empty_topics(tmp_path: Path) -> None:
    bag = write_ros1(tmp_path / "t.bag", [m for m in turtle_messages(0.4) if m.topic == POSE])
    with open_recording(bag) as rec:
        require_topics(rec, [POSE])
        with pytest.raises(
            TopicMapError, match=r"t\.bag: topic /turtle1/cmd_vel: mapped .* not in"
        ):
            require_topics(rec, [POSE, CMD])
    from mcap.writer import Writer

    path = tmp_path / "e.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("s", "jsonschema", b"{}")
        w.register_channel("/quiet", "json", sid)
        loud = w.register_channel("/loud", "json", sid)
        w.add_message(loud, log_time=1, data=b"{}", publish_time=1)
        w.finish()
    with open_recording(path) as rec:
        require_topics(rec, ["/loud", "/quiet"], nonempty=["/loud"])  # /quiet: reward-like
        with pytest.raises(TopicMapError, match=r"e\.mcap: topic /quiet: mapped .* no messages"):
            require_topics(rec, ["/loud", "/quiet"])


def test_require_cdr_rejects_topics_without_a_cdr_header(tmp_path: Path) -> None:
    with open_recording(write_float64(tmp_path / "f.mcap", {"/f": [1.0]})) as rec:
        require_cdr(rec, ["/f", "/missing"], "m.toml", "cdr_little_endian")  # missing: elsewhere
    with open_recording(write_rosbag2(tmp_path / "b", turtle_messages(0.2))) as rec:
        require_cdr(rec, [POSE, CMD], "m.toml", "cdr_little_endian")
    with (
        open_recording(write_ros1(tmp_path / "t.bag", turtle_messages(0.2))) as rec,
        pytest.raises(
            TopicMapError,
            match=r"^m\.toml: cdr_little_endian: topic /turtle1/pose of .*t\.bag: a ROS 1 bag "
            r"has no CDR header \(its messages are always little-endian\); list only ROS 2 cdr",
        ),
    ):
        require_cdr(rec, [POSE], "m.toml", "cdr_little_endian")
    state = TOPICS["state"]
    with (
        open_recording(write_json(tmp_path / "j.mcap", docking_messages(1))) as rec,
        pytest.raises(
            TopicMapError,
            match=rf"^m\.toml: cdr_little_endian: topic {state} of .*j\.mcap: its encoding is "
            r"'json', which has no CDR header",
        ),
    ):
        require_cdr(rec, [state], "m.toml", "cdr_little_endian")

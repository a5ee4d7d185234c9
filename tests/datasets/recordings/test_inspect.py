"""Tests of dockrl.datasets.recordings.inspect: per-topic counts, rates, spans; merged JSON."""

from __future__ import annotations

from pathlib import Path

import pytest

from dockrl.datasets.recordings.inspect import format_summary, inspect_json, summarize
from tests.mcap_builders import write_float64
from tests.ros_builders import CMD, POSE, T0, turtle_messages, write_ros1, write_rosbag2


def test_summary_counts_rates_and_spans(tmp_path: Path) -> None:
    bag = write_ros1(tmp_path / "t.bag", turtle_messages(2.0))
    s = summarize(bag)
    assert s.format == "ros1" and s.messages == 110
    pose = next(t for t in s.topics if t.topic == POSE)
    assert (pose.type, pose.encoding, pose.count) == ("turtlesim/msg/Pose", "ros1", 100)
    assert pose.first_ns == T0 and pose.last_ns == T0 + 99 * 20_000_000
    assert pose.rate_hz == pytest.approx(50.0)
    cmd = next(t for t in s.topics if t.topic == CMD)
    assert cmd.rate_hz == pytest.approx(5.0)
    assert s.duration_s == pytest.approx((99 * 20 - 0) / 1000)
    text = format_summary(s)
    assert text.splitlines()[0] == f"{bag}  (ros1, 1.98 s, 110 messages)"
    assert any(
        line.split()[:4] == [POSE, "turtlesim/msg/Pose", "ros1", "100"]
        for line in text.splitlines()
    )


def test_inspect_json_merges_topics_over_inputs(tmp_path: Path) -> None:
    a = summarize(write_ros1(tmp_path / "a.bag", turtle_messages(2.0)))
    b = summarize(write_rosbag2(tmp_path / "b", turtle_messages(1.0)))
    out = inspect_json([a, b])
    assert out["messages"] == 110 + 55
    assert [i["format"] for i in out["inputs"]] == ["ros1", "rosbag2-sqlite"]
    pose = next(t for t in out["topics"] if t["topic"] == POSE)
    assert pose["count"] == 150 and pose["type"] == "turtlesim/msg/Pose"
    assert pose["encoding"] == "ros1|cdr"
    assert pose["rate_hz"] == pytest.approx(50.0)
    assert pose["cdr_header"] == "CDR_LE"  # the rosbag2 bag's; the ROS 1 bag has none
    assert set(pose) == {"topic", "type", "encoding", "count", "rate_hz", "cdr_header"}
    assert [t.cdr_header for t in a.topics] == [None, None]


def test_summary_reads_the_first_cdr_header_without_decoding(tmp_path: Path) -> None:
    path = write_float64(tmp_path / "pj.mcap", {"/be": [1.0, 2.0]})
    le = write_float64(tmp_path / "le.mcap", {"/le": [1.0]}, header=bytes([0, 1, 0, 0]))
    (be_topic,) = summarize(path).topics
    assert (be_topic.cdr_header, be_topic.big_endian, be_topic.count) == ("CDR_BE", True, 2)
    (le_topic,) = summarize(le).topics
    assert (le_topic.cdr_header, le_topic.big_endian) == ("CDR_LE", False)
    assert "note: /be: the CDR header says big-endian" in format_summary(summarize(path))
    assert "note:" not in format_summary(summarize(le))

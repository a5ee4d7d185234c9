"""Tests of dockrl.datasets.recordings.open: the reader is picked from the content, by table."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from dockrl.datasets.recordings.mcap import McapSource
from dockrl.datasets.recordings.open import OPENERS, open_recording, recording_kind
from dockrl.datasets.recordings.rosbag import Ros1Bag, Rosbag2
from dockrl.errors import McapFormatError, SourceError
from tests.mcap_builders import docking_messages, write_json
from tests.ros_builders import POSE, turtle_messages, write_ros1, write_rosbag2


def test_kind_comes_from_the_content_not_the_name(tmp_path: Path) -> None:
    mcap = write_json(tmp_path / "a.mcap", docking_messages(1))
    shutil.copy(mcap, tmp_path / "really-mcap.bag")
    ros1 = write_ros1(tmp_path / "t.bag", turtle_messages(0.2))
    shutil.copy(ros1, tmp_path / "t.mcap")
    bag = write_rosbag2(tmp_path / "turtle.mcap", turtle_messages(0.2))  # a dir named .mcap
    db3 = next(bag.glob("*.db3"))
    assert [recording_kind(p) for p in (mcap, tmp_path / "really-mcap.bag")] == ["mcap"] * 2
    assert [recording_kind(p) for p in (ros1, tmp_path / "t.mcap")] == ["ros1"] * 2
    assert recording_kind(bag) == recording_kind(db3) == "rosbag2"
    assert set(OPENERS) == {"mcap", "ros1", "rosbag2"}
    for path, cls in ((mcap, McapSource), (tmp_path / "t.mcap", Ros1Bag), (bag, Rosbag2)):
        with open_recording(path) as rec:
            assert isinstance(rec, cls)
    with open_recording(bag) as rec:
        assert rec.format == "rosbag2-sqlite" and POSE in rec.channels


def test_unknown_files_and_plain_directories(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(SourceError, match=r"notes\.txt: not a recording \(expected an MCAP"):
        open_recording(tmp_path / "notes.txt")
    (tmp_path / "d").mkdir()
    with pytest.raises(SourceError, match=r"d: a directory without metadata\.yaml is not a bag"):
        open_recording(tmp_path / "d")
    (tmp_path / "bad.mcap").write_bytes(b"garbage" * 10)  # the suffix's reader names it
    with pytest.raises(McapFormatError, match=r"bad\.mcap: not an MCAP file \(bad magic\)"):
        open_recording(tmp_path / "bad.mcap")
    (tmp_path / "empty.bag").write_bytes(b"")
    with pytest.raises(SourceError, match=r"empty\.bag: not a readable ROS 1 bag"):
        open_recording(tmp_path / "empty.bag")

"""Tests of the ROS 2 MCAP episode recorder."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2.reader import read_ros2_messages

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.recorder import EpisodeRecorder, state_msgdef

NAMES = ["d", "phi", "alpha"]
TYPE = "dockrl_msgs/msg/DockForwardState"


def _record(path: Path, *, image: bool) -> None:
    img = np.arange(4 * 5 * 3, dtype=np.uint8).reshape(4, 5, 3)
    with EpisodeRecorder(path, state_type=TYPE, state_names=NAMES, step_period_s=0.5) as rec:
        rec.record_step(
            [30.0, math.nan, 0.1], "F", true_pose=(0.3, 0.01, 0.2), image=img if image else None
        )
        rec.record_step([25.0, 1.5, -0.1], "TL", true_pose=(0.25, 0.0, 0.1), docked_after=True)
        rec.add_metadata("dockrl", {"outcome": "success", "start_pose": [0.3, 0.01, 0.2]})
        assert rec.n_steps == 2


def test_topics_schemas_and_order(tmp_path: Path) -> None:
    path = tmp_path / "ep.mcap"
    _record(path, image=True)
    msgs = list(read_ros2_messages(str(path)))
    topics = [m.channel.topic for m in msgs]
    assert topics == [
        "/camera/image_raw",
        "/docking/state",
        "/ground_truth/pose",
        "/cmd/action",
        "/docking/docked",
        "/docking/state",
        "/ground_truth/pose",
        "/cmd/action",
        "/docking/docked",
    ]
    times = [m.log_time_ns for m in msgs]
    assert times == sorted(times)
    by_topic = {m.channel.topic: m for m in msgs}
    assert by_topic["/docking/state"].schema.name == TYPE
    assert by_topic["/camera/image_raw"].schema.name == "sensor_msgs/msg/Image"
    img = by_topic["/camera/image_raw"].ros_msg
    assert (img.height, img.width, img.encoding, img.step) == (4, 5, "rgb8", 15)
    assert bytes(img.data) == np.arange(60, dtype=np.uint8).tobytes()
    states = [m.ros_msg for m in msgs if m.channel.topic == "/docking/state"]
    assert states[0].d == 30.0 and math.isnan(states[0].phi) and states[1].alpha == -0.1
    actions = [m.ros_msg.data for m in msgs if m.channel.topic == "/cmd/action"]
    assert actions == ["F", "TL"]
    docked = [m.ros_msg.data for m in msgs if m.channel.topic == "/docking/docked"]
    assert docked == [False, True]
    # step period: second state 0.5 s after the first
    st = [m.log_time_ns for m in msgs if m.channel.topic == "/docking/state"]
    assert st[1] - st[0] == 500_000_000


def test_no_image_topic_without_images(tmp_path: Path) -> None:
    path = tmp_path / "ep.mcap"
    _record(path, image=False)
    topics = {m.channel.topic for m in read_ros2_messages(str(path))}
    assert "/camera/image_raw" not in topics


def test_metadata_written(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    path = tmp_path / "ep.mcap"
    _record(path, image=False)
    with path.open("rb") as fh:
        meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    assert meta["dockrl"]["outcome"] == "success"
    assert meta["dockrl"]["start_pose"] == "[0.3, 0.01, 0.2]"


def test_wrong_state_size_raises_and_removes_file(tmp_path: Path) -> None:
    path = tmp_path / "ep.mcap"
    with (
        pytest.raises(EvaluationError, match=r"ep.mcap: state: expected 3 values"),
        EpisodeRecorder(path, state_type=TYPE, state_names=NAMES) as rec,
    ):
        rec.record_step([1.0, 2.0], "F")
    assert not path.exists()


def test_bad_image_raises(tmp_path: Path) -> None:
    path = tmp_path / "ep.mcap"
    with (
        pytest.raises(EvaluationError, match=r"ep.mcap: image: expected uint8"),
        EpisodeRecorder(path, state_type=TYPE, state_names=NAMES) as rec,
    ):
        rec.record_step([1.0, 2.0, 3.0], "F", image=np.zeros((4, 5), np.uint8))


def test_bad_constructor_args(tmp_path: Path) -> None:
    with pytest.raises(EvaluationError, match=r"state_names: need at least one"):
        EpisodeRecorder(tmp_path / "a.mcap", state_type=TYPE, state_names=[])
    with pytest.raises(EvaluationError, match=r"step_period_s: must exceed"):
        EpisodeRecorder(tmp_path / "a.mcap", state_type=TYPE, state_names=NAMES, step_period_s=0)
    with pytest.raises(EvaluationError, match=r"no-dir/a.mcap: cannot create recording"):
        EpisodeRecorder(tmp_path / "no-dir" / "a.mcap", state_type=TYPE, state_names=NAMES)


def test_state_msgdef_bundles_header() -> None:
    text = state_msgdef(NAMES)
    assert "MSG: std_msgs/Header" in text and "MSG: builtin_interfaces/Time" in text
    assert text.splitlines()[1:4] == ["float64 d", "float64 phi", "float64 alpha"]

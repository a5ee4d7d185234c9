"""Tests of dockrl.datasets.recordings.suggest: the skeleton is a topic map ingest accepts."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.recordings.inspect import summarize
from dockrl.datasets.recordings.model import find_recordings
from dockrl.datasets.recordings.suggest import suggest_map
from dockrl.datasets.recordings.topic_map import parse_topic_map
from dockrl.errors import SourceError
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from tests.mcap_builders import write_float64
from tests.ros_builders import CMD, POSE, T0, RosMsg, turtle_messages, write_ros1, write_rosbag2


def _suggest(paths: list[Path]) -> str:
    return suggest_map(paths, [summarize(p) for p in paths])


def test_turtle_skeleton_guesses_and_ingests_after_deleting(tmp_path: Path) -> None:
    bag = write_ros1(tmp_path / "t.bag", turtle_messages(2.0))
    text = _suggest([bag])
    data = tomllib.loads(text)
    assert data["clock"] == {"topic": POSE}  # the busy topic (50 Hz), not the 5 Hz commands
    assert data["state"]["topic"] == POSE
    assert data["state"]["fields"] == ["x", "y", "theta", "linear_velocity", "angular_velocity"]
    assert data["action"] == {
        "topic": CMD,
        "fields": ["linear.x", "linear.y", "linear.z", "angular.x", "angular.y", "angular.z"],
        "max_age": 0.6,
    }
    assert data["fps"] == 50 and text.count("GUESS") >= 4
    # the user deletes what does not apply: whole lines only
    drop = ('"linear_velocity",', '"angular_velocity",', '"linear.y",', '"linear.z",',
            '"angular.x",', '"angular.y",')  # fmt: skip
    kept = "\n".join(line for line in text.splitlines() if line.strip() not in drop)
    (tmp_path / "map.toml").write_text(kept)
    tm = parse_topic_map(tomllib.loads(kept))
    assert tm.state.names == ("x", "y", "theta") and tm.action.names == ("linear.x", "angular.z")
    res = ingest([bag], tmp_path / "map.toml", tmp_path / "ds", IngestOptions(workers=0))
    reader = DatasetReader(res.output)
    assert reader.num_frames == 94  # the poses from the first command on
    assert reader.info.features["action"].names == ["linear.x", "angular.z"]


def test_joint_state_skeleton_selects_by_name(tmp_path: Path) -> None:
    msgs = [
        RosMsg("/joints", T0 + k * 10**8, "sensor_msgs/msg/JointState", {"a": 0.1 * k, "b": 1.0})
        for k in range(5)
    ]
    msgs += [RosMsg(CMD, T0 + k * 10**8 + 1, "geometry_msgs/msg/Twist", {}) for k in range(5)]
    bag = write_rosbag2(tmp_path / "j", sorted(msgs, key=lambda m: m.log_time))
    data = tomllib.loads(_suggest([bag]))
    assert data["state"] == {
        "topic": "/joints",
        "field": "position",
        "by_name": "name",
        "names": ["a", "b"],
        "max_age": 0.3,
    }
    res = ingest([bag], _write(tmp_path, data), tmp_path / "ds", IngestOptions(workers=0))
    assert DatasetReader(res.output).num_frames == 5


def _write(tmp_path: Path, data: dict[str, object]) -> Path:
    import json

    lines = []
    for key, value in data.items():
        if isinstance(value, dict):
            continue
        lines.append(f"{key} = {json.dumps(value)}")
    for key, value in data.items():
        if isinstance(value, dict):
            lines.append(f"[{key}]")
            lines += [f"{k} = {json.dumps(v)}" for k, v in value.items()]
    path = tmp_path / "m.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_corpus_skeletons_ingest(corpus: Path, tmp_path: Path) -> None:
    """The suggested map ingests as it says: one frame per clock message (inspect's count,
    read apart from ingest), the state and action as wide as their field lists, and an
    action field that is also a state field of the same topic holds the same values in
    both columns (a frame dropped, a field read into the wrong column, or values of
    another message fail it)."""
    for i, rel in enumerate(["ros2-mcap-evo-nav2/nav2_turtlebot.mcap", "ros2-db3-turtle-cmd-vel"]):
        (path,) = find_recordings([corpus / rel])
        text = _suggest([path])
        (tmp_path / f"m{i}.toml").write_text(text)
        res = ingest([path], tmp_path / f"m{i}.toml", tmp_path / f"ds{i}", IngestOptions(workers=0))
        reader = DatasetReader(res.output)
        tm = tomllib.loads(text)
        counts = {t.topic: t.count for t in summarize(path).topics}
        assert reader.num_frames == counts[tm["clock"]["topic"]] > 0
        table = reader.episode_table(0, ["observation.state", "action"])
        state = np.asarray(table.column("observation.state").to_pylist())
        action = np.asarray(table.column("action").to_pylist())
        assert state.shape == (reader.num_frames, len(tm["state"]["fields"]))
        assert action.shape == (reader.num_frames, len(tm["action"]["fields"]))
        assert tm["action"]["topic"] == tm["state"]["topic"]  # both corpus files: one topic
        shared = [f for f in tm["action"]["fields"] if f in tm["state"]["fields"]]
        assert shared
        for name in shared:
            a = action[:, tm["action"]["fields"].index(name)]
            b = state[:, tm["state"]["fields"].index(name)]
            np.testing.assert_allclose(a, b, rtol=1e-6)
        assert np.ptp(state, axis=0).max() > 0  # not one repeated message


def test_nothing_to_suggest_is_an_error(tmp_path: Path) -> None:
    from mcap.writer import Writer

    path = tmp_path / "e.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("x", "data_tamer", b"")
        cid = w.register_channel("/x", "data_tamer", sid)
        w.add_message(cid, log_time=1, data=b"\x00", publish_time=1)
        w.finish()
    with pytest.raises(SourceError, match=r"e\.mcap: no decodable topic"):
        _suggest([path])


def test_big_endian_topics_get_a_commented_cdr_little_endian(tmp_path: Path) -> None:
    pj = write_float64(tmp_path / "pj.mcap", {"/a": [0.0, 3.3, 6.6], "/b": [1.0, 2.0, 3.0]})
    text = _suggest([pj])
    assert '# cdr_little_endian = ["/a", "/b"]' in text.splitlines()
    # uncommented, the skeleton ingests with the little-endian values
    fixed = text.replace("# cdr_little_endian", "cdr_little_endian")
    tm = parse_topic_map(tomllib.loads(fixed), "s.toml")
    assert tm.cdr_little_endian == ("/a", "/b")
    res = ingest([pj], tm, tmp_path / "ds", IngestOptions(workers=0))
    values = DatasetReader(res.output).table(["observation.state", "action"]).to_pylist()
    flat = [v for row in values for col in row.values() for v in np.ravel(col)]
    assert all(abs(v) <= 6.6 for v in flat) and max(flat) == pytest.approx(6.6)
    plain = _suggest([write_rosbag2(tmp_path / "b", turtle_messages(1.0))])
    assert "cdr_little_endian" not in plain

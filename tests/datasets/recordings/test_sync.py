"""Tests of dockrl.datasets.recordings.sync: the streaming as-of join."""

from __future__ import annotations

import itertools
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dockrl.datasets.recordings.mcap import McapSource, SourceMessage
from dockrl.datasets.recordings.sync import EpisodeEnd, SyncedFrame, SyncStats, sync_frames
from dockrl.datasets.recordings.topic_map import TopicMap, parse_topic_map
from dockrl.errors import SourceError, SyncError, TopicMapError
from tests.mcap_builders import (
    MS,
    T0,
    TOPICS,
    Msg,
    docking_messages,
    topic_map_toml,
    write_json,
    write_ros2,
)

S, A, IMG, DOCK = TOPICS["state"], TOPICS["action"], TOPICS["image"], TOPICS["docked"]


def tmap(extra: str = "", **kw: Any) -> TopicMap:
    return parse_topic_map(tomllib.loads(topic_map_toml("json", extra=extra, **kw)), "map")


def run(
    tmp_path: Path, msgs: list[Msg], tm: TopicMap, writer: Any = write_json
) -> tuple[list[SyncedFrame], list[EpisodeEnd], SyncStats]:
    path = writer(tmp_path / "r.mcap", msgs)
    stats = SyncStats()
    with McapSource(path) as src:
        events = list(sync_frames(src.iter_messages(tm.topics()), tm, str(path), stats))
    frames = [e for e in events if isinstance(e, SyncedFrame)]
    ends = [e for e in events if isinstance(e, EpisodeEnd)]
    return frames, ends, stats


def st(t: int, d: float) -> Msg:
    return Msg(S, t, "state", {"d": d, "phi": 0.0, "alpha": 0.0})


def test_docking_recording_frames(tmp_path: Path) -> None:
    frames, ends, stats = run(tmp_path, docking_messages(5), tmap())
    assert stats.warnings == []
    assert [int(f.action[0]) for f in frames] == [0, 1, 2, 3, 4]
    np.testing.assert_allclose(frames[2].state, [80.0, 0.2, -0.1], rtol=1e-6)
    assert frames[2].state.dtype == np.float32 and frames[0].action.dtype == np.int64
    assert [f.done for f in frames] == [False] * 4 + [True]
    assert frames[-1].success and frames[-1].reward == 1.0
    assert all(f.reward == 0.0 for f in frames[:-1])
    assert ends == [EpisodeEnd(0, 5, True, "dock forward")]
    report = stats.to_dict()
    assert report["episodes"] == 1 and report["frames"] == 5 and report["dropped"] == {}
    assert report["sync_age_s"][S] == {"p50": pytest.approx(0.001), "p95": pytest.approx(0.001)}
    assert report["sync_age_s"][IMG]["p50"] == pytest.approx(0.002)


def test_as_of_never_uses_a_later_message(tmp_path: Path) -> None:
    msgs = [
        st(T0, 1.0),
        Msg(A, T0 + 10 * MS, "action", "F"),
        st(T0 + 10 * MS, 2.0),  # same time as the action: "at or before" counts it
        st(T0 + 11 * MS, 3.0),  # later: never used for the action at +10 ms
        Msg(A, T0 + 20 * MS, "action", "B"),
        st(T0 + 25 * MS, 4.0),
    ]
    frames, _, _ = run(tmp_path, msgs, tmap(camera=False, success=False))
    assert [float(f.state[0]) for f in frames] == [2.0, 3.0]
    assert frames[-1].success is False and frames[-1].reward == 0.0


def test_stale_and_missing_frames_are_dropped_by_reason(tmp_path: Path) -> None:
    msgs = [
        Msg(A, T0, "action", "F"),  # no state yet -> missing
        st(T0 + 1 * MS, 1.0),
        Msg(A, T0 + 2 * MS, "action", "L"),  # kept
        Msg(A, T0 + 900 * MS, "action", "R"),  # state 899 ms old > 0.5 s -> stale
        st(T0 + 950 * MS, 2.0),
        Msg(A, T0 + 960 * MS, "action", "TL"),  # kept
    ]
    frames, ends, stats = run(tmp_path, msgs, tmap(camera=False, success=False))
    assert [int(f.action[0]) for f in frames] == [2, 4]
    assert stats.dropped == {f"missing:{S}": 1, f"stale:{S}": 1}
    assert stats.warnings == [
        f"2 of 4 frames dropped (most: missing:{S} x1); check the max_age values"
    ]
    assert ends[0].frames == 2 and stats.to_dict()["dropped"] == {
        f"missing:{S}": 1,
        f"stale:{S}": 1,
    }


def test_stale_camera_drops_frame(tmp_path: Path) -> None:
    msgs = docking_messages(3)
    # drop the camera image of step 2: the step-1 image is 100 ms old, then 300 ms for step 3
    msgs = [m for m in msgs if not (m.topic == IMG and m.log_time >= T0 + 200 * MS)]
    msgs += [st(T0 + 500 * MS, 5.0), Msg(A, T0 + 500 * MS + 1, "action", "F")]
    frames, _, stats = run(tmp_path, msgs, tmap(success=False))
    assert len(frames) == 3  # steps 0, 1, and 2 (image 102 ms old < 0.2 s)
    assert stats.dropped == {f"stale:{IMG}": 1}


def test_rate_clock_frames_at_fixed_times(tmp_path: Path) -> None:
    msgs = [st(T0 + k * 40 * MS, float(k)) for k in range(6)]
    msgs.insert(0, Msg(A, T0, "action", "F"))
    msgs.append(Msg(A, T0 + 150 * MS, "action", "B"))
    msgs.sort(key=lambda m: m.log_time)
    tm = tmap(camera=False, success=False, clock="rate_hz = 10")
    frames, _, _ = run(tmp_path, msgs, tm)
    # ticks at 0, 100, 200 ms; last message at 200 ms
    assert [f.time_ns - T0 for f in frames] == [0, 100 * MS, 200 * MS]
    assert [float(f.state[0]) for f in frames] == [0.0, 2.0, 5.0]
    assert [int(f.action[0]) for f in frames] == [0, 0, 1]


def test_marker_split_episodes_and_success_per_episode(tmp_path: Path) -> None:
    msgs = docking_messages(6, markers=(1, 4), camera=None)
    extra = '[episodes]\nsplit = "marker"\ntopic = "/episode"\n'
    frames, ends, stats = run(tmp_path, msgs, tmap(extra, camera=False))
    assert [(e.episode, e.frames) for e in ends] == [(0, 3), (1, 2)]
    assert [f.episode for f in frames] == [0, 0, 0, 1, 1]
    assert stats.dropped == {"no_episode": 1}
    assert [e.success for e in ends] == [False, True]
    assert [f.done for f in frames] == [False, False, True, False, True]


def test_reward_sums_messages_until_next_frame(tmp_path: Path) -> None:
    msgs = docking_messages(4, reward=True, camera=None, docked=None)
    extra = '[reward]\ntopic = "/reward"\n'
    frames, _, _ = run(tmp_path, msgs, tmap(extra, camera=False, success=False))
    # reward of step k (0.5 k) is logged after action k -> belongs to frame k
    assert [f.reward for f in frames] == [0.0, 0.5, 1.0, 1.5]


def test_task_topic(tmp_path: Path) -> None:
    msgs = [Msg("/task", T0 - 5, "string", "dock backward"), *docking_messages(2, camera=None)]
    text = (
        topic_map_toml("json", camera=False).replace('task = "dock forward"', "")
        + '[task]\ntopic = "/task"\n'
    )
    tm = parse_topic_map(tomllib.loads(text))
    frames, ends, _ = run(tmp_path, msgs, tm)
    assert {f.task for f in frames} == {"dock backward"} and ends[0].task == "dock backward"


def test_vector_action_and_integer_labels(tmp_path: Path) -> None:
    msgs = [st(T0, 1.0), Msg(A, T0 + 1, "vector", [0.5, -0.25])]
    text = topic_map_toml("json", camera=False, success=False).replace(
        'names = ["F", "B", "L", "R", "TL", "TR"]', 'names = ["vx", "wz"]\nvector = true'
    )
    frames, _, _ = run(tmp_path, msgs, parse_topic_map(tomllib.loads(text)))
    assert frames[0].action.dtype == np.float32
    np.testing.assert_allclose(frames[0].action, [0.5, -0.25])
    msgs = [st(T0, 1.0), Msg(A, T0 + 1, "float", 3)]
    frames, _, _ = run(tmp_path, msgs, tmap(camera=False, success=False))
    assert frames[0].action.tolist() == [3]


def test_ros2_and_json_give_the_same_frames(tmp_path: Path) -> None:
    msgs = docking_messages(4)
    a, _, _ = run(tmp_path, msgs, tmap())
    b, _, _ = run(tmp_path, msgs, tmap(), writer=write_ros2)
    assert [f.action.tolist() for f in a] == [f.action.tolist() for f in b]
    np.testing.assert_array_equal(np.stack([f.state for f in a]), np.stack([f.state for f in b]))


def test_sync_streams_without_reading_ahead() -> None:
    """Frames come out while the input is still being consumed (bounded memory)."""
    tm = tmap(camera=False, success=False)
    consumed = 0

    def endless() -> Iterator[SourceMessage]:
        nonlocal consumed
        for k in itertools.count():
            t = T0 + k * 10 * MS
            for topic, payload in ((S, {"d": 1.0, "phi": 0.0, "alpha": 0.0}), (A, {"data": "F"})):
                consumed += 1
                yield SourceMessage("mem", topic, t + (topic == A), b"", lambda _b, p=payload: p)

    frames = list(itertools.islice(sync_frames(endless(), tm, "mem"), 50))
    assert len(frames) == 50 and consumed < 110


# --- bad input ----------------------------------------------------------------
def test_nan_in_state_is_an_error(tmp_path: Path) -> None:
    msgs = docking_messages(3, camera=None, state=lambda k: (1.0, float("nan") if k == 1 else 0, 0))
    with pytest.raises(SourceError, match=r"r\.mcap: topic /perception/state: field phi: nan"):
        run(tmp_path, msgs, tmap(camera=False))


def test_inf_in_state_is_an_error_even_with_allow_nan(tmp_path: Path) -> None:
    msgs = docking_messages(3, camera=None, state=lambda k: (float("inf"), 0.0, 0.0))
    text = topic_map_toml("json", camera=False).replace("max_age = 0.5", "allow_nan = true")
    with pytest.raises(SourceError, match=r"field d: inf in the state"):
        run(tmp_path, msgs, parse_topic_map(tomllib.loads(text)))


def test_allow_nan_keeps_absent_values(tmp_path: Path) -> None:
    msgs = docking_messages(2, camera=None, state=lambda k: (float("nan"), 0.0, 0.0))
    text = topic_map_toml("json", camera=False).replace("max_age = 0.5", "allow_nan = true")
    frames, _, _ = run(tmp_path, msgs, parse_topic_map(tomllib.loads(text)))
    assert np.isnan(frames[0].state[0]) and len(frames) == 2


def _unindexed(path: Path, msgs: list[Msg]) -> Path:
    return write_json(path, msgs, indexed=False)


def test_decreasing_log_times_without_an_index_are_an_error(tmp_path: Path) -> None:
    msgs = docking_messages(3, camera=None)
    msgs[4], msgs[5] = msgs[5], msgs[4]
    with pytest.raises(
        SyncError, match=r"r\.mcap: topic .*: log_time \d+ is before the prev.*clock_reset"
    ):
        run(tmp_path, msgs, tmap(camera=False), writer=_unindexed)


def test_indexed_out_of_order_file_is_read_in_log_time_order(tmp_path: Path) -> None:
    msgs = docking_messages(6, camera=None)
    shuffled = msgs[len(msgs) // 2 :] + msgs[: len(msgs) // 2]  # stored out of order
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    in_order, _, _ = run(tmp_path / "a", msgs, tmap(camera=False))
    assert len(in_order) == 6
    for chunk in (1024 * 1024, 200):  # one chunk, and many overlapping chunks
        path = write_json(tmp_path / "b" / f"r{chunk}.mcap", shuffled, chunk_size=chunk)
        tm = tmap(camera=False)
        with McapSource(path) as src:
            times = [m.log_time for m in src.iter_messages(tm.topics())]
            events = list(sync_frames(src.iter_messages(tm.topics()), tm, str(path)))
        assert times == sorted(times) and len(times) == len(msgs)
        got = [e for e in events if isinstance(e, SyncedFrame)]
        assert [f.time_ns for f in got] == [f.time_ns for f in in_order]
        np.testing.assert_array_equal([f.state for f in got], [f.state for f in in_order])


def test_empty_episode_is_an_error(tmp_path: Path) -> None:
    msgs = [Msg(A, T0, "action", "F"), st(T0 + 1, 1.0)]  # the only action has no state
    with pytest.raises(SyncError, match=r"r\.mcap: episode 0 .*empty episode.*missing:"):
        run(tmp_path, msgs, tmap(camera=False, success=False))


def test_marker_logged_before_the_first_message_is_an_error(tmp_path: Path) -> None:
    msgs = [*docking_messages(2, camera=None), Msg("/episode", 1, "string", "x")]
    extra = '[episodes]\nsplit = "marker"\ntopic = "/episode"\n'
    with pytest.raises(SyncError, match=r"log_time 1 is before"):
        run(tmp_path, msgs, tmap(extra, camera=False), writer=_unindexed)


def test_no_marker_is_an_error(tmp_path: Path) -> None:
    extra = '[episodes]\nsplit = "marker"\ntopic = "/episode"\n'
    path = write_json(tmp_path / "m.mcap", docking_messages(2, camera=None))
    tm = tmap(extra, camera=False)
    with McapSource(path) as src, pytest.raises(SyncError, match=r"/episode: no episode marker"):
        list(sync_frames(src.iter_messages(tm.topics() - {"/episode"}), tm, str(path)))


def test_unknown_action_label(tmp_path: Path) -> None:
    msgs = docking_messages(2, camera=None, actions=lambda k: "JUMP")
    with pytest.raises(SourceError, match=r"field data: unknown action label 'JUMP'"):
        run(tmp_path, msgs, tmap(camera=False))


def test_action_index_out_of_range(tmp_path: Path) -> None:
    msgs = [st(T0, 1.0), Msg(A, T0 + 1, "float", 9)]
    with pytest.raises(SourceError, match=r"action index 9 out of range 0\.\.5"):
        run(tmp_path, msgs, tmap(camera=False, success=False))


def test_missing_field(tmp_path: Path) -> None:
    msgs = docking_messages(2, camera=None)
    text = topic_map_toml("json", camera=False).replace('"alpha"]', '"beta"]')
    with pytest.raises(TopicMapError, match=r"topic /perception/state: field beta: not in"):
        run(tmp_path, msgs, parse_topic_map(tomllib.loads(text)))


def test_non_numeric_state_field(tmp_path: Path) -> None:
    msgs = [Msg(S, T0, "string", "far"), Msg(A, T0 + 1, "action", "F")]
    text = topic_map_toml("json", camera=False, success=False).replace(
        'fields = ["d", "phi", "alpha"]', 'field = "data"\nnames = ["d"]'
    )
    with pytest.raises(SourceError, match=r"field data: expected numbers, got 'far'"):
        run(tmp_path, msgs, parse_topic_map(tomllib.loads(text)))


def test_no_messages_is_an_error(tmp_path: Path) -> None:
    tm = tmap(camera=False)
    with pytest.raises(SyncError, match=r"x\.mcap: no message on the mapped topics"):
        list(sync_frames(iter([]), tm, "x.mcap"))


def test_reward_before_first_frame_is_a_warning(tmp_path: Path) -> None:
    msgs = [Msg(TOPICS["reward"], T0 - 1, "float", 2.0), *docking_messages(2, camera=None)]
    extra = '[reward]\ntopic = "/reward"\n'
    frames, _, stats = run(tmp_path, msgs, tmap(extra, camera=False, success=False))
    assert [f.reward for f in frames] == [0.0, 0.0]
    assert stats.warnings == ["1 reward message(s) before an episode's first frame ignored"]


# --- real-log mappings: Twist actions, several topics, names, clock resets -------
def _ros_run(path: Path, text: str) -> tuple[list[SyncedFrame], list[EpisodeEnd], SyncStats]:
    from dockrl.datasets.recordings.open import open_recording

    tm = parse_topic_map(tomllib.loads(text), "map")
    stats = SyncStats()
    with open_recording(path) as rec:
        msgs = rec.iter_messages(tm.topics(), order=tm.order)
        events = list(sync_frames(msgs, tm, str(path), stats))
    frames = [e for e in events if isinstance(e, SyncedFrame)]
    return frames, [e for e in events if isinstance(e, EpisodeEnd)], stats


def test_twist_action_fields_on_a_ros1_bag(tmp_path: Path) -> None:
    from tests.ros_builders import TURTLE_MAP, turtle_messages, write_ros1

    bag = write_ros1(tmp_path / "t.bag", turtle_messages(2.0))
    frames, ends, stats = _ros_run(bag, TURTLE_MAP)
    assert len(frames) == 10 and len(ends) == 1 and stats.dropped == {}
    np.testing.assert_allclose(
        [f.action for f in frames[:4]], [[0.0, -0.5], [2.0, 0.0], [0.0, 0.5], [2.0, -0.5]]
    )
    assert frames[0].action.dtype == np.float32 and frames[0].action.shape == (2,)
    # the state is the pose logged 1 ms before each command (k = 5, 15, ...)
    np.testing.assert_allclose([f.state[0] for f in frames[:2]], [1.05, 1.15], rtol=1e-6)


def test_scalar_vector_field_and_several_sources(tmp_path: Path) -> None:
    from tests.ros_builders import CMD, POSE, turtle_messages, write_ros1

    bag = write_ros1(tmp_path / "t.bag", turtle_messages(1.0))
    text = f"""
fps = 5
task = "t"
[clock]
topic = "{CMD}"
[[state.sources]]
topic = "{POSE}"
fields = ["x", "theta"]
names = ["px", "heading"]
max_age = 0.1
[[state.sources]]
topic = "{CMD}"
field = "linear.x"
names = ["last_speed"]
[action]
topic = "{CMD}"
field = "angular.z"
vector = true
names = ["turn"]
"""
    frames, _, _ = _ros_run(bag, text)
    assert len(frames) == 5
    np.testing.assert_allclose(frames[1].state, [1.15, 1.5, 2.0], rtol=1e-6)
    np.testing.assert_allclose([f.action[0] for f in frames], [-0.5, 0.0, 0.5, -0.5, 0.0])
    tm = parse_topic_map(tomllib.loads(text))
    assert tm.state.names == ("px", "heading", "last_speed") and tm.action.names == ("turn",)


def _joints(tmp_path: Path, orders: list[list[str]]) -> Path:
    from tests.ros_builders import RosMsg, write_rosbag2

    msgs = []
    for k, order in enumerate(orders):
        values = {"elbow": 1.0 + k, "wrist": 10.0 + k, "gripper": 100.0}
        t = 10**18 + k * 10**8
        msgs.append(
            RosMsg("/joints", t, "sensor_msgs/msg/JointState", {n: values[n] for n in order})
        )
    return write_rosbag2(tmp_path / "j", msgs)


JOINT_MAP = """
fps = 10
task = "t"
[clock]
topic = "/joints"
[state]
topic = "/joints"
field = "position"
by_name = "name"
names = ["wrist", "elbow"]
[action]
topic = "/joints"
field = "position"
by_name = "name"
names = ["gripper"]
vector = true
"""


def test_by_name_picks_joints_whatever_their_order(tmp_path: Path) -> None:
    bag = _joints(tmp_path, [["elbow", "wrist", "gripper"], ["gripper", "wrist", "elbow"]])
    frames, _, _ = _ros_run(bag, JOINT_MAP)
    np.testing.assert_allclose([f.state for f in frames], [[10.0, 1.0], [11.0, 2.0]])
    np.testing.assert_allclose([f.action for f in frames], [[100.0], [100.0]])


def test_by_name_missing_name_is_an_error(tmp_path: Path) -> None:
    bag = _joints(tmp_path, [["elbow", "wrist", "gripper"], ["elbow", "gripper"]])
    with pytest.raises(TopicMapError, match=r"topic /joints: field name: name 'wrist' not in"):
        _ros_run(bag, JOINT_MAP)


TWO_ARMS = """
fps = 10
task = "t"
[clock]
topic = "/left/joints"
[[state.sources]]
topic = "/left/joints"
field = "position"
by_name = "name"
names = ["wrist", "elbow"]
prefix = "left_"
[[state.sources]]
topic = "/right/joints"
field = "position"
by_name = "name"
names = ["wrist", "elbow"]
prefix = "right_"
rename = { elbow = "forearm" }
[action]
topic = "/left/joints"
field = "position"
by_name = "name"
names = ["gripper"]
vector = true
prefix = "left_"
"""


def test_two_arms_with_the_same_joint_names_are_prefixed(tmp_path: Path) -> None:
    from tests.ros_builders import RosMsg, write_rosbag2

    msgs = []
    for k in range(3):
        t = 10**18 + k * 10**8
        for arm, off in (("/left/joints", 0.0), ("/right/joints", 50.0)):
            values = {"elbow": 1.0 + k + off, "wrist": 10.0 + k + off, "gripper": 100.0 + off}
            msgs.append(RosMsg(arm, t + int(off), "sensor_msgs/msg/JointState", values))
    bag = write_rosbag2(tmp_path / "two", msgs)
    frames, _, _ = _ros_run(bag, TWO_ARMS)
    np.testing.assert_allclose(
        [f.state for f in frames], [[11.0, 2.0, 60.0, 51.0], [12.0, 3.0, 61.0, 52.0]]
    )
    np.testing.assert_allclose([f.action[0] for f in frames], [100.0] * len(frames))
    tm = parse_topic_map(tomllib.loads(TWO_ARMS))
    assert tm.state.names == ("left_wrist", "left_elbow", "right_wrist", "right_forearm")
    assert tm.action.names == ("left_gripper",)


def _runs(tmp_path: Path, runs: list[int], *, cmd_from: int = 0, indexed: bool = True) -> Path:
    """One log with several runs that each restart the clock at 0 (JSON MCAP, file order)."""
    msgs: list[Msg] = []
    for r, steps in enumerate(runs):
        for k in range(steps):
            t = 1 + k * 100 * MS
            msgs.append(st(t, float(10 * r + k)))
            if r >= cmd_from:
                msgs.append(Msg(A, t + MS, "action", "F" if k % 2 else "B"))
    return write_json(tmp_path / "runs.mcap", msgs, indexed=indexed)


RESET = '[episodes]\nsplit = "clock_reset"\n'


def test_clock_reset_splits_a_multi_run_log(tmp_path: Path) -> None:
    path = _runs(tmp_path, [3, 4, 2])
    frames, ends, stats = run_path(path, tmap(RESET, camera=False, success=False))
    assert [e.frames for e in ends] == [3, 4, 2] and stats.episodes == 3
    assert [f.episode for f in frames] == [0] * 3 + [1] * 4 + [2] * 2
    np.testing.assert_allclose([f.state[0] for f in frames[3:7]], [10, 11, 12, 13])
    assert [f.done for f in frames] == [False, False, True, False, False, False, True, False, True]


def test_clock_reset_skips_and_counts_empty_runs(tmp_path: Path) -> None:
    path = _runs(tmp_path, [3, 2, 4], cmd_from=2)  # early runs logged before the commands
    frames, ends, stats = run_path(path, tmap(RESET, camera=False, success=False))
    assert [e.episode for e in ends] == [2] and len(frames) == 4
    assert stats.empty_episodes == 2 and stats.to_dict()["empty_episodes"] == 2


def test_without_clock_reset_the_error_names_the_option(tmp_path: Path) -> None:
    path = _runs(tmp_path, [2, 2], indexed=False)  # (an indexed file would be read sorted)
    with pytest.raises(SyncError, match=r'log times must not decrease.*split = "clock_reset"'):
        run_path(path, tmap(camera=False, success=False))


def test_a_file_with_no_frame_at_all_stays_an_error(tmp_path: Path) -> None:
    msgs = [
        st(1, 1.0),
        Msg(A, 200 * MS, "action", "F"),
        st(1, 2.0),
        Msg(A, 300 * MS, "action", "F"),
    ]
    path = write_json(tmp_path / "r.mcap", msgs)  # every command too late for its state
    text = topic_map_toml("json", extra=RESET, camera=False, success=False)
    tm = parse_topic_map(tomllib.loads(text.replace("max_age = 0.5", "max_age = 0.01")))
    with pytest.raises(SyncError, match=r"r\.mcap: no frame in the file \(2 empty episode"):
        run_path(path, tm)


def test_mapped_topic_without_messages_is_an_error(tmp_path: Path) -> None:
    path = write_json(tmp_path / "r.mcap", docking_messages(3, camera=None))
    text = topic_map_toml("json", camera=False, success=False)
    data = tomllib.loads(text)
    first = {k: v for k, v in data["state"].items()}
    data["state"] = {"sources": [first, {"topic": "/quiet", "field": "v", "names": ["q"]}]}
    tm = parse_topic_map(data, "map")
    with (
        McapSource(path) as src,
        pytest.raises(TopicMapError, match=r"r\.mcap: topic /quiet: mapped .* no messages"),
    ):
        list(sync_frames(src.iter_messages(tm.topics()), tm, str(path)))


def run_path(path: Path, tm: TopicMap) -> tuple[list[SyncedFrame], list[EpisodeEnd], SyncStats]:
    stats = SyncStats()
    with McapSource(path) as src:
        msgs = src.iter_messages(tm.topics(), order=tm.order)
        events = list(sync_frames(msgs, tm, str(path), stats))
    frames = [e for e in events if isinstance(e, SyncedFrame)]
    return frames, [e for e in events if isinstance(e, EpisodeEnd)], stats

"""Tests of the teleop-sim stage: MCAP files, topic map, report, ingest round trip."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2.reader import read_ros2_messages

from dockrl.errors import OutputExistsError, PipelineError
from dockrl.pipeline.stages.teleop import load_starts, record_demonstrations, topic_map_toml


def test_forward_demos_files_topics_and_report(tmp_path: Path) -> None:
    rep = record_demonstrations("dock-forward", 3, tmp_path / "demos", seed=4)
    assert rep.attempts == 3 and rep.kept + rep.discarded == 3 and rep.kept >= 2
    names = sorted(p.name for p in (tmp_path / "demos").glob("*.mcap"))
    assert names == sorted(p.name for p in rep.files)
    report = json.loads((tmp_path / "demos" / "teleop_report.json").read_text())
    assert report["kept"] == rep.kept and report["discarded"] == rep.discarded
    assert report["mean_steps_kept"] == pytest.approx(np.mean(rep.steps_kept))
    msgs = list(read_ros2_messages(str(rep.files[0])))
    topics = [m.channel.topic for m in msgs]
    n = topics.count("/cmd/action")
    assert n == report["episodes"][int(rep.files[0].stem[-4:])]["steps"]
    assert topics.count("/docking/state") == n and topics.count("/docking/docked") == n
    assert "/camera/image_raw" not in topics
    docked = [m.ros_msg.data for m in msgs if m.channel.topic == "/docking/docked"]
    assert docked == [False] * (n - 1) + [True]
    # one state message just before each action command
    for i, m in enumerate(msgs):
        if m.channel.topic == "/cmd/action":
            prev = [p for p in msgs[:i] if p.channel.topic == "/docking/state"][-1]
            assert prev.log_time_ns < m.log_time_ns
            assert m.ros_msg.data in {"F", "B", "L", "R", "TL", "TR"}
    state = next(m.ros_msg for m in msgs if m.channel.topic == "/docking/state")
    assert 35.0 < state.d < 50.0 and abs(state.alpha) < 0.35


def test_same_seed_same_recordings(tmp_path: Path) -> None:
    a = record_demonstrations("dock-backward", 2, tmp_path / "a", seed=9)
    b = record_demonstrations("dock-backward", 2, tmp_path / "b", seed=9)
    assert [p.name for p in a.files] == [p.name for p in b.files]
    for pa, pb in zip(a.files, b.files, strict=True):
        ma = [(m.channel.topic, m.log_time_ns) for m in read_ros2_messages(str(pa))]
        mb = [(m.channel.topic, m.log_time_ns) for m in read_ros2_messages(str(pb))]
        assert ma == mb


def test_topic_map_is_valid_toml_matching_the_recording() -> None:
    fwd = tomllib.loads(topic_map_toml("dock-forward", images=False))
    assert fwd["fps"] == 2 and fwd["clock"]["topic"] == "/cmd/action"
    assert fwd["state"]["fields"] == ["d", "phi", "alpha"]
    assert fwd["state"]["allow_nan"] is True  # NaN = "marker not detected"
    assert fwd["success"] == {"topic": "/docking/docked", "field": "data"}
    assert "cameras" not in fwd
    back = tomllib.loads(topic_map_toml("dock-backward", images=True))
    assert back["state"]["allow_nan"] is True
    assert back["cameras"]["head"]["topic"] == "/camera/image_raw"


def test_ingest_reads_the_recordings(tmp_path: Path) -> None:
    from dockrl.datasets.lerobot.reader import DatasetReader
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest

    rep = record_demonstrations("dock-backward", 2, tmp_path / "demos", seed=1)
    ingest([tmp_path / "demos"], rep.topic_map, tmp_path / "ds", IngestOptions(image_mode=True))
    ds = DatasetReader(tmp_path / "ds")
    assert ds.num_episodes == rep.kept
    assert ds.num_frames == sum(rep.steps_kept)
    ep = ds.episode(0, decode_video=False)
    assert ep.frames["observation.state"].shape == (rep.steps_kept[0], 3)
    assert bool(ep.frames["next.success"][-1]) and ep.frames["next.reward"][-1] == 1.0


def test_starts_file(tmp_path: Path) -> None:
    starts = tmp_path / "starts.json"
    starts.write_text(json.dumps([[0.40, 0.02, math.pi], [0.38, -0.03, 3.0]]))
    poses = load_starts(starts)
    rep = record_demonstrations("dock-forward", None, tmp_path / "d", starts=poses, seed=0)
    assert rep.attempts == 2
    got = [e["start"] for e in rep.episodes]
    assert got[0][:2] == pytest.approx([0.40, 0.02]) and got[1][:2] == pytest.approx([0.38, -0.03])


def test_failed_demo_from_a_start_is_redone_from_the_same_start(tmp_path: Path) -> None:
    pose = [(0.40, 0.02, math.pi)]
    # 2 steps never dock: three attempts from the one start, all discarded
    rep = record_demonstrations("dock-forward", None, tmp_path / "a", starts=pose, max_steps=2)
    assert rep.attempts == 3 and rep.kept == 0
    assert [e["start"][:2] for e in rep.episodes] == [pytest.approx([0.40, 0.02])] * 3
    assert len({e["seed"] for e in rep.episodes}) == 3
    once = record_demonstrations(
        "dock-forward", None, tmp_path / "b", starts=pose, max_steps=2, tries_per_start=1
    )
    assert once.attempts == 1
    # a successful demo moves on to the next start at once
    ok = record_demonstrations("dock-forward", None, tmp_path / "c", starts=pose * 2, seed=0)
    assert ok.attempts == ok.kept == 2
    with pytest.raises(PipelineError, match=r"tries_per_start: must be an integer >= 1, got 0"):
        record_demonstrations("dock-forward", None, tmp_path / "e", starts=pose, tries_per_start=0)


def test_keep_failed_keeps_aborted_demos(tmp_path: Path) -> None:
    rep = record_demonstrations(
        "dock-forward", 2, tmp_path / "d", seed=0, max_steps=2, keep_failed=True
    )
    assert rep.kept == 2 and rep.steps_kept == []
    assert rep.outcomes == {"aborted:max_steps": 2}
    msgs = list(read_ros2_messages(str(rep.files[0])))
    assert not any(m.ros_msg.data for m in msgs if m.channel.topic == "/docking/docked")
    dropped = record_demonstrations("dock-forward", 2, tmp_path / "e", seed=0, max_steps=2)
    assert dropped.kept == 0 and dropped.discarded == 2


def test_bad_inputs(tmp_path: Path) -> None:
    known = r"\(known: dock-backward, dock-forward\)"
    with pytest.raises(PipelineError, match=rf"^env: unknown docking task 'gridworld' {known}"):
        record_demonstrations("gridworld", 1, tmp_path)
    with pytest.raises(PipelineError, match=r"perception: unknown mode 'lidar'"):
        record_demonstrations("dock-forward", 1, tmp_path, perception="lidar")
    with pytest.raises(PipelineError, match=r"n_episodes: must be >= 1"):
        record_demonstrations("dock-forward", 0, tmp_path)
    with pytest.raises(PipelineError, match=r"n_episodes: required without starts"):
        record_demonstrations("dock-forward", None, tmp_path)
    with pytest.raises(PipelineError, match=r"teleop-sim: suboptimal_prob: .*suboptimal_prob"):
        record_demonstrations("dock-forward", 1, tmp_path, suboptimal_prob=2.0)
    bad = tmp_path / "s.json"
    bad.write_text("[[0.4, 0.0]]")
    with pytest.raises(PipelineError, match=r"s.json: starts\[0\]: expected 3 finite numbers"):
        load_starts(bad)
    bad.write_text("{not json")
    with pytest.raises(PipelineError, match=r"s.json: line 1: not valid JSON"):
        load_starts(bad)
    bad.write_text("[]")
    with pytest.raises(PipelineError, match=r"s.json: starts: expected a non-empty JSON list"):
        load_starts(bad)
    with pytest.raises(PipelineError, match=r"nope.json: no such start-pose file"):
        load_starts(tmp_path / "nope.json")


def test_until_kept_attempts_until_enough_demos(tmp_path: Path) -> None:
    rep = record_demonstrations(
        "dock-forward", 3, tmp_path / "d", seed=2, max_steps=13, until_kept=True
    )
    assert rep.kept == 3 and rep.discarded >= 1  # 13 steps are too few for some starts
    assert rep.attempts == rep.kept + rep.discarded == len(rep.episodes)
    plain = record_demonstrations("dock-forward", 3, tmp_path / "e", seed=2, max_steps=13)
    assert plain.attempts == 3 and plain.kept < 3
    # the same attempts are the same episodes
    assert [e["seed"] for e in plain.episodes] == [e["seed"] for e in rep.episodes[:3]]


def test_refuses_directory_with_mcap_files_unless_overwrite(tmp_path: Path) -> None:
    out = tmp_path / "d"
    first = record_demonstrations("dock-forward", 3, out, seed=0)
    with pytest.raises(OutputExistsError, match=r"d: already holds \d+ MCAP files"):
        record_demonstrations("dock-forward", 1, out, seed=0)
    again = record_demonstrations("dock-forward", 1, out, seed=0, overwrite=True)
    assert sorted(p.name for p in out.glob("*.mcap")) == [p.name for p in again.files]
    assert len(first.files) >= 2 > len(again.files)


def test_rendered_perception_logs_rgb8_images(tmp_path: Path) -> None:
    rep = record_demonstrations(
        "dock-forward", 1, tmp_path / "r", perception="rendered", max_steps=2, keep_failed=True
    )
    msgs = [
        m for m in read_ros2_messages(str(rep.files[0])) if m.channel.topic == "/camera/image_raw"
    ]
    assert len(msgs) == 2
    img = msgs[0].ros_msg
    assert (img.encoding, img.height, img.width, img.step) == ("rgb8", 240, 320, 960)
    pixels = np.frombuffer(bytes(img.data), np.uint8).reshape(240, 320, 3)
    assert pixels.std() > 5  # a real rendered frame, not a blank
    assert (
        tomllib.loads(rep.topic_map.read_text())["cameras"]["head"]["topic"] == "/camera/image_raw"
    )


def test_report_is_strict_json_when_nothing_is_kept(tmp_path: Path) -> None:
    rep = record_demonstrations("dock-forward", 1, tmp_path / "d", starts=[(9.0, 9.0, 0.0)])
    assert rep.kept == 0 and rep.attempts == 3  # outside the workspace, tried 3 times
    text = (tmp_path / "d" / "teleop_report.json").read_text()
    report = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in the report"))
    assert report["mean_steps_kept"] is None and report["std_steps_kept"] is None
    assert report["outcomes"] == {"aborted:workspace": 3}

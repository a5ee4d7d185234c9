"""Tests of the teleop-sim stage: MCAP files, topic map, report, ingest round trip."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages

from dockrl.errors import OutputExistsError, PipelineError
from dockrl.pipeline.stages.teleop import (
    TeleopOptions,
    load_starts,
    record_demonstrations,
    topic_map_toml,
)


def test_forward_demos_files_topics_and_report(tmp_path: Path) -> None:
    rep = record_demonstrations(
        "dock-forward", tmp_path / "demos", TeleopOptions(n_episodes=3, seed=4)
    )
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
    a = record_demonstrations("dock-backward", tmp_path / "a", TeleopOptions(n_episodes=2, seed=9))
    b = record_demonstrations("dock-backward", tmp_path / "b", TeleopOptions(n_episodes=2, seed=9))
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

    rep = record_demonstrations(
        "dock-backward", tmp_path / "demos", TeleopOptions(n_episodes=2, seed=1)
    )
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
    rep = record_demonstrations("dock-forward", tmp_path / "d", TeleopOptions(starts=poses, seed=0))
    assert rep.attempts == 2
    got = [e["start"] for e in rep.episodes]
    assert got[0][:2] == pytest.approx([0.40, 0.02]) and got[1][:2] == pytest.approx([0.38, -0.03])


def test_failed_demo_from_a_start_is_redone_from_the_same_start(tmp_path: Path) -> None:
    pose = [(0.40, 0.02, math.pi)]
    # 2 steps never dock: three attempts from the one start, all discarded
    rep = record_demonstrations(
        "dock-forward", tmp_path / "a", TeleopOptions(starts=pose, max_steps=2)
    )
    assert rep.attempts == 3 and rep.kept == 0
    assert [e["start"][:2] for e in rep.episodes] == [pytest.approx([0.40, 0.02])] * 3
    assert len({e["seed"] for e in rep.episodes}) == 3
    once = record_demonstrations(
        "dock-forward", tmp_path / "b", TeleopOptions(starts=pose, max_steps=2, tries_per_start=1)
    )
    assert once.attempts == 1
    # a successful demo moves on to the next start at once
    ok = record_demonstrations(
        "dock-forward", tmp_path / "c", TeleopOptions(starts=pose * 2, seed=0)
    )
    assert ok.attempts == ok.kept == 2
    with pytest.raises(PipelineError, match=r"tries_per_start: must be an integer >= 1, got 0"):
        record_demonstrations(
            "dock-forward", tmp_path / "e", TeleopOptions(starts=pose, tries_per_start=0)
        )


def test_keep_failed_keeps_aborted_demos(tmp_path: Path) -> None:
    rep = record_demonstrations(
        "dock-forward",
        tmp_path / "d",
        TeleopOptions(n_episodes=2, seed=0, max_steps=2, keep_failed=True),
    )
    assert rep.kept == 2 and rep.steps_kept == []
    assert rep.outcomes == {"aborted:max_steps": 2}
    msgs = list(read_ros2_messages(str(rep.files[0])))
    assert not any(m.ros_msg.data for m in msgs if m.channel.topic == "/docking/docked")
    dropped = record_demonstrations(
        "dock-forward", tmp_path / "e", TeleopOptions(n_episodes=2, seed=0, max_steps=2)
    )
    assert dropped.kept == 0 and dropped.discarded == 2


def test_bad_inputs(tmp_path: Path) -> None:
    known = r"\(known: dock-backward, dock-forward\)"
    with pytest.raises(PipelineError, match=rf"^env: unknown docking task 'gridworld' {known}"):
        record_demonstrations("gridworld", tmp_path, TeleopOptions(n_episodes=1))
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


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_episodes": 1, "perception": "lidar"}, r"perception: unknown mode 'lidar' \(known: "),
        ({"n_episodes": 0}, r"n_episodes: must be >= 1, got 0"),
        ({"n_episodes": 2.5}, r"n_episodes: must be >= 1, got 2.5"),
        ({}, r"n_episodes: required without starts"),
        ({"n_episodes": 1, "suboptimal_prob": 2.0},
         r"suboptimal_prob: must be in \[0, 1\], got 2.0"),
        ({"n_episodes": 1, "suboptimal_prob": math.nan}, r"suboptimal_prob: must be in \[0, 1\]"),
        ({"n_episodes": 1, "end_on": "never"}, r"end_on: expected one of perception, operator"),
        ({"n_episodes": 1, "max_steps": 0}, r"max_steps: must be an integer >= 1, got 0"),
        ({"n_episodes": 1, "seed": -1}, r"seed: must be an integer >= 0 or None, got -1"),
        ({"starts": []}, r"starts: no start poses"),
        ({"starts": [(0.4, 0.0)]}, r"starts\[0\]: expected 3 numbers \(x, y, yaw\)"),
        ({"starts": [(0.4, 0.0, math.inf)]}, r"starts\[0\]: expected 3 finite numbers"),
        ({"starts": [(0.4, 0.0, 3.0)], "start_metadata": [{}, {}]},
         r"start_metadata: needs one dict per start \(2 for 1 starts\)"),
        ({"n_episodes": 1, "start_metadata": [{}]}, r"start_metadata: .*\(1 for no starts\)"),
        ({"starts": [(0.4, 0.0, 3.0)], "start_metadata": ["x"]},
         r"start_metadata: every item must be a dict"),
    ],
)  # fmt: skip
def test_options_are_checked_on_construction(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(PipelineError, match=rf"^teleop-sim: {message}"):
        TeleopOptions(**kwargs)


def test_options_hold_the_starts_as_float_tuples() -> None:
    opts = TeleopOptions(starts=[[0.4, np.float64(0.02), 3]], start_metadata=[{"a": 1}])
    assert opts.starts == ((0.4, 0.02, 3.0),) and opts.episodes == 1
    assert all(type(v) is float for v in opts.starts[0])
    assert opts.start_metadata == ({"a": 1},)


def test_start_metadata_goes_into_each_start_s_recording(tmp_path: Path) -> None:
    starts = [(0.40, 0.02, math.pi), (0.38, -0.03, 3.0)]
    meta = [{"refine": {"request": 0}}, {"refine": {"request": 1}}]
    opts = TeleopOptions(starts=starts, start_metadata=meta, seed=0)
    rep = record_demonstrations("dock-forward", tmp_path / "d", opts)
    kept = [e for e in rep.episodes if e["file"]]
    assert {e["start_index"] for e in kept} == {0, 1}
    for entry in kept:
        with (tmp_path / "d" / entry["file"]).open("rb") as f:
            records = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
        refine = json.loads(records["dockrl.teleop"]["refine"])
        assert refine == {"request": entry["start_index"]}


def test_until_kept_attempts_until_enough_demos(tmp_path: Path) -> None:
    rep = record_demonstrations(
        "dock-forward",
        tmp_path / "d",
        TeleopOptions(n_episodes=3, seed=2, max_steps=13, until_kept=True),
    )
    assert rep.kept == 3 and rep.discarded >= 1  # 13 steps are too few for some starts
    assert rep.attempts == rep.kept + rep.discarded == len(rep.episodes)
    plain = record_demonstrations(
        "dock-forward", tmp_path / "e", TeleopOptions(n_episodes=3, seed=2, max_steps=13)
    )
    assert plain.attempts == 3 and plain.kept < 3
    # the same attempts are the same episodes
    assert [e["seed"] for e in plain.episodes] == [e["seed"] for e in rep.episodes[:3]]


def test_refuses_directory_with_mcap_files_unless_overwrite(tmp_path: Path) -> None:
    out = tmp_path / "d"
    first = record_demonstrations("dock-forward", out, TeleopOptions(n_episodes=3, seed=0))
    with pytest.raises(OutputExistsError, match=r"d: already holds \d+ MCAP files"):
        record_demonstrations("dock-forward", out, TeleopOptions(n_episodes=1, seed=0))
    again = record_demonstrations(
        "dock-forward", out, TeleopOptions(n_episodes=1, seed=0, overwrite=True)
    )
    assert sorted(p.name for p in out.glob("*.mcap")) == [p.name for p in again.files]
    assert len(first.files) >= 2 > len(again.files)


def test_rendered_perception_logs_rgb8_images(tmp_path: Path) -> None:
    rep = record_demonstrations(
        "dock-forward",
        tmp_path / "r",
        TeleopOptions(n_episodes=1, perception="rendered", max_steps=2, keep_failed=True),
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
    rep = record_demonstrations(
        "dock-forward", tmp_path / "d", TeleopOptions(n_episodes=1, starts=[(9.0, 9.0, 0.0)])
    )
    assert rep.kept == 0 and rep.attempts == 3  # outside the workspace, tried 3 times
    text = (tmp_path / "d" / "teleop_report.json").read_text()
    report = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in the report"))
    assert report["mean_steps_kept"] is None and report["std_steps_kept"] is None
    assert report["outcomes"] == {"aborted:workspace": 3}


def test_geometry_drives_the_station_and_is_recorded(tmp_path: Path) -> None:
    geometry = {"marker_spacing": 0.09, "marker_size": 0.035}
    options = TeleopOptions(n_episodes=1, seed=4, geometry=geometry)
    rep = record_demonstrations("dock-forward", tmp_path / "g", options)
    with rep.files[0].open("rb") as fh:
        meta = {r.name: r.metadata for r in make_reader(fh).iter_metadata()}
    assert json.loads(meta["dockrl.teleop"]["geometry"]) == geometry
    plain = record_demonstrations(
        "dock-forward", tmp_path / "p", TeleopOptions(n_episodes=1, seed=4)
    )
    with plain.files[0].open("rb") as fh:
        meta = {r.name: r.metadata for r in make_reader(fh).iter_metadata()}
    assert "geometry" not in meta["dockrl.teleop"]  # the default station records nothing new
    with pytest.raises(PipelineError, match=r"^teleop-sim: geometry: marker_width: unknown key"):
        TeleopOptions(n_episodes=1, geometry={"marker_width": 0.1})
    with pytest.raises(PipelineError, match=r"^teleop-sim: geometry: marker_size: must be > 0"):
        TeleopOptions(n_episodes=1, geometry={"marker_size": 0})
    with pytest.raises(PipelineError, match=r"^teleop-sim: geometry: expected a table"):
        TeleopOptions(n_episodes=1, geometry=[0.03])  # type: ignore[arg-type]

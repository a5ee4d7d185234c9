"""Tests of ingest's reading side (dockrl/pipeline/stages/ingest_read.py) on ROS bags and real logs.

The three recordings a new user brings: a ROS 1 turtlesim-style bag, a ROS 2
sqlite bag and a multi-run RL log whose clock restarts every run.
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.recordings.topic_map import parse_topic_map
from dockrl.errors import (
    DockrlError,
    EncodingError,
    PipelineError,
    SourceError,
    SyncError,
    TopicMapError,
)
from dockrl.pipeline.stages.ingest import IngestOptions, expand_inputs, ingest
from dockrl.pipeline.stages.ingest_read import file_events
from dockrl.pipeline.stages.ingest_report import big_endian_as_is
from tests.corruption import CORRUPTION, corrupt
from tests.mcap_builders import MS, TOPICS, Msg, topic_map_toml, write_float64, write_json
from tests.ros_builders import (
    TURTLE_MAP,
    set_wal,
    turtle_messages,
    write_ros1,
    write_rosbag2,
)


def _map(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "map.toml"
    path.write_text(text)
    return path


def _hashes(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_ros1_turtle_bags_become_one_dataset(tmp_path: Path) -> None:
    recs = tmp_path / "recs"
    recs.mkdir()
    write_ros1(recs / "a.bag", turtle_messages(2.0))
    write_ros1(recs / "b.bag", turtle_messages(1.0), compression="lz4")
    res = ingest([recs], _map(tmp_path, TURTLE_MAP), tmp_path / "ds", IngestOptions(workers=0))
    reader = DatasetReader(res.output)
    assert [e.length for e in reader.episodes] == [10, 5]
    feats = reader.info.features
    assert feats["observation.state"].names == ["x", "y", "theta"]
    assert feats["action"].dtype == "float32" and feats["action"].names == ["linear.x", "angular.z"]
    ep = reader.episode(0)
    np.testing.assert_allclose(ep.frames["action"][:2], [[0.0, -0.5], [2.0, 0.0]])
    np.testing.assert_allclose(ep.frames["observation.state"][0], [1.05, 2.0, 0.5], rtol=1e-6)
    assert "actions" not in reader.metadata  # a vector action names no labels


def test_ros2_sqlite_bag_dir_and_wal_input_unchanged(tmp_path: Path) -> None:
    bag = write_rosbag2(tmp_path / "turtle.mcap", turtle_messages(2.0))  # a dir named .mcap
    set_wal(next(bag.glob("*.db3")))
    before = _hashes(bag)
    res = ingest([bag], _map(tmp_path, TURTLE_MAP), tmp_path / "ds", IngestOptions(workers=1))
    assert _hashes(bag) == before  # no -wal / -shm, nothing touched
    assert res.report["files"][0]["path"] == str(bag)  # the bag counts as one input
    assert DatasetReader(res.output).num_frames == 10


def test_ros2_bag_without_definitions_uses_the_ros_distro(tmp_path: Path) -> None:
    bag = write_rosbag2(tmp_path / "b", turtle_messages(1.0), definitions=False)
    with pytest.raises(EncodingError, match=r"turtlesim/msg/Pose: .*\(try another ros_distro\)"):
        ingest([bag], _map(tmp_path, TURTLE_MAP), tmp_path / "ds", IngestOptions(workers=0))
    assert not (tmp_path / "ds").exists()


def test_report_lists_topics_decoded_with_a_typestore(tmp_path: Path) -> None:
    good = write_rosbag2(tmp_path / "good", turtle_messages(1.0))
    bad = tmp_path / "bad.db3"
    bad.write_bytes(b"SQLite format 3\x00" + bytes(100))  # a broken .db3: skipped
    text = 'typestore_types = ["geometry_msgs/msg/Twist"]\n' + TURTLE_MAP
    res = ingest(
        [good, bad],
        _map(tmp_path, text),
        tmp_path / "ds",
        IngestOptions(workers=1, on_error="skip"),
    )
    ok, skipped = res.report["files"]
    assert ok["decoded_with"] == {
        "/turtle1/cmd_vel": "geometry_msgs/msg/Twist of the ROS 2 humble typestore "
        "(typestore_types names it; the recording's definition is not used)"
    }
    assert skipped["status"] == "skipped" and skipped["decoded_with"] == {}
    assert ok["cdr_big_endian"] == {} and skipped["cdr_big_endian"] == {}
    saved = json.loads(res.report_path.read_text())
    assert saved["files"][0]["decoded_with"] == ok["decoded_with"]


def _rl_log(path: Path, runs: list[int], *, indexed: bool = True) -> Path:
    msgs: list[Msg] = []
    for r, steps in enumerate(runs):
        for k in range(steps):
            t = 1 + k * 100 * MS  # every run restarts its clock
            state = {"d": float(40 - k), "phi": float(r), "alpha": 0.0}
            msgs.append(Msg(TOPICS["state"], t, "state", state))
            if r > 0:  # the first run was logged before the command topic existed
                msgs.append(Msg(TOPICS["action"], t + MS, "action", "F"))
    return write_json(path, msgs, indexed=indexed)


def test_multi_run_rl_log_with_clock_reset(tmp_path: Path) -> None:
    log = _rl_log(tmp_path / "rl.mcap", [3, 4, 2, 5])
    text = topic_map_toml("json", camera=False, success=False, extra="")
    text += '[episodes]\nsplit = "clock_reset"\n'
    res = ingest([log], _map(tmp_path, text), tmp_path / "ds", IngestOptions(workers=0))
    reader = DatasetReader(res.output)
    assert [e.length for e in reader.episodes] == [4, 2, 5]
    assert res.report["summary"]["empty_episodes"] == 1
    assert res.report["files"][0]["empty_episodes"] == 1
    phi = [reader.episode(i).frames["observation.state"][0, 1] for i in range(3)]
    assert phi == [1.0, 2.0, 3.0]
    meta = reader.metadata["episodes"]
    assert [meta[str(i)]["file_episode"] for i in range(3)] == [1, 2, 3]
    no_reset = _map(tmp_path, text.replace('split = "clock_reset"', 'split = "file"'))
    unindexed = _rl_log(tmp_path / "u.mcap", [2, 2], indexed=False)
    with pytest.raises(SyncError, match=r'must not decrease; .*split = "clock_reset"'):
        ingest([unindexed], no_reset, tmp_path / "ds2", IngestOptions(workers=0))


def test_unmapped_undecodable_topic_does_not_stop_the_file(tmp_path: Path) -> None:
    from mcap.writer import Writer

    path = tmp_path / "r.mcap"
    with path.open("wb") as f:  # a good JSON log plus an unmapped data_tamer topic
        w = Writer(f)
        w.start()
        good = w.register_schema("s", "jsonschema", b"{}")
        bad = w.register_schema("x", "data_tamer", b"???")
        st = w.register_channel(TOPICS["state"], "json", good)
        act = w.register_channel(TOPICS["action"], "json", good)
        junk = w.register_channel("/junk", "data_tamer", bad)
        for k in range(3):
            t = 10**9 + k * 10**8
            body = {"d": 1.0 * k, "phi": 0.0, "alpha": 0.0}
            w.add_message(st, log_time=t, data=json.dumps(body).encode(), publish_time=t)
            w.add_message(junk, log_time=t, data=b"\x00", publish_time=t)
            w.add_message(act, log_time=t + 1, data=b'{"data": "F"}', publish_time=t + 1)
        w.finish()
    text = topic_map_toml("json", camera=False, success=False)
    res = ingest([path], _map(tmp_path, text), tmp_path / "ds", IngestOptions(workers=0))
    assert DatasetReader(res.output).num_frames == 3
    mapped = "\n".join(
        line.replace(TOPICS["state"], "/junk") if line.startswith("topic") else line
        for line in text.splitlines()
    )
    with pytest.raises(EncodingError, match=r"r\.mcap: topic /junk: unknown message encoding"):
        ingest([path], _map(tmp_path, mapped), tmp_path / "ds2", IngestOptions(workers=0))
    assert not (tmp_path / "ds2").exists()


def test_expand_inputs_counts_bag_dirs_once(tmp_path: Path) -> None:
    bag = write_rosbag2(tmp_path / "recs" / "bag", turtle_messages(0.2))
    ros1 = write_ros1(tmp_path / "recs" / "x.bag", turtle_messages(0.2))
    assert expand_inputs([tmp_path / "recs"]) == [bag, ros1]


def test_out_of_order_chunks_are_read_sorted_with_a_warning(tmp_path: Path) -> None:
    from tests.mcap_builders import docking_messages

    msgs = docking_messages(8, camera=None)
    half = len(msgs) // 2
    path = write_json(tmp_path / "r.mcap", msgs[half:] + msgs[:half], chunk_size=300)
    text = topic_map_toml("json", camera=False)
    res = ingest([path], _map(tmp_path, text), tmp_path / "ds", IngestOptions(workers=0))
    assert DatasetReader(res.output).num_frames == 8
    assert any("stored out of log-time order" in w for w in res.report["files"][0]["warnings"])


# --- fuzz: corrupted bags through the whole read path ------------------------------
_SEEDS: dict[str, bytes] = {}


def _seed_bag(tmp_path: Path) -> Path:
    bag = tmp_path / "seedbag"
    if not bag.exists():
        write_rosbag2(bag, turtle_messages(1.0))
    return bag


@pytest.mark.slow
def test_fuzz_corrupted_bags_yield_only_dockrl_errors(tmp_path: Path) -> None:
    """Corrupted ROS 1 bags, db3 files and metadata.yaml give frames or one-line
    DockrlErrors; the error event is reached for each target, and for ``ros1-chunks``
    (bytes damaged inside the chunk only, the index intact) also by bags that open and
    then fail while their messages are read. Damage anywhere in a file mostly fails at
    opening (all 24 errors of the three-target version did), so a reader that ended its
    messages quietly at a damaged chunk passed the per-target count."""
    errors: dict[str, int] = {}
    phases: dict[str, int] = {}

    @settings(max_examples=60, deadline=None, derandomize=True)
    @given(
        target=st.sampled_from(["ros1", "ros1-chunks", "db3", "metadata.yaml"]),
        ops=st.lists(CORRUPTION, min_size=1, max_size=3),
    )
    def one(target: str, ops: list[tuple[str, float, float]]) -> None:
        path, events = _fuzz_bag_events(tmp_path, target, ops)
        for kind, payload in events:
            if kind == "error":
                assert isinstance(payload, DockrlError) and "\n" not in str(payload), payload
                assert not isinstance(payload, PipelineError), payload  # not a wrapped bug
                errors[target] = errors.get(target, 0) + 1
                if target == "ros1-chunks":
                    where = _failing_phase(path)
                    phases[where] = phases.get(where, 0) + 1

    one()
    assert set(errors) == {"ros1", "ros1-chunks", "db3", "metadata.yaml"}, errors
    assert phases.get("messages", 0) > 0, phases  # measured: open 6, messages 4


def _fuzz_bag_events(
    tmp_path: Path, target: str, ops: list[tuple[str, float, float]]
) -> tuple[Path, list[tuple[str, Any]]]:
    if not _SEEDS:
        _SEEDS["ros1"] = write_ros1(tmp_path / "seed.bag", turtle_messages(1.0)).read_bytes()
        bag = _seed_bag(tmp_path)
        _SEEDS["db3"] = next(bag.glob("*.db3")).read_bytes()
        _SEEDS["metadata.yaml"] = (bag / "metadata.yaml").read_bytes()
    case = tmp_path / f"case-{target}"
    if case.exists():
        shutil.rmtree(case)
    if target.startswith("ros1"):
        case.mkdir()
        path = case / "fuzz.bag"
        seed = _SEEDS["ros1"]
        path.write_bytes(corrupt(seed, ops) if target == "ros1" else _corrupt_chunk(seed, ops))
    else:
        shutil.copytree(_seed_bag(tmp_path), case)
        victim = next(case.glob("*.db3")) if target == "db3" else case / "metadata.yaml"
        victim.write_bytes(corrupt(_SEEDS[target], ops))
        path = case
    tm = parse_topic_map(tomllib.loads(TURTLE_MAP), "map")
    return path, list(file_events(str(path), tm))


def _corrupt_chunk(bag: bytes, ops: list[tuple[str, float, float]]) -> bytes:
    """``bag`` with only the bytes of its chunk damaged (from the chunk record, op 0x05,
    to the first index record, op 0x04), its length kept: truncations become flips."""
    lo, hi = bag.index(b"op=\x05"), bag.index(b"op=\x04")
    kept = [("flip" if kind == "truncate" else kind, a, b) for kind, a, b in ops]
    return bag[:lo] + corrupt(bag[lo:hi], kept)[: hi - lo] + bag[hi:]


def _failing_phase(path: Path) -> str:
    """Where the reader alone fails on ``path``: ``open``, ``messages`` or neither."""
    from dockrl.datasets.recordings.open import open_recording

    try:
        src = open_recording(path)
    except DockrlError:
        return "open"
    with src:
        try:
            for _ in src.iter_messages(list(src.channels)):
                pass
        except DockrlError:
            return "messages"
    return "decode"


FLOAT64_MAP = """
fps = 10
task = "plot"
[clock]
topic = "/good"
[state]
topic = "/good"
fields = ["data"]
dtype = "float64"
[action]
topic = "/good"
field = "data"
vector = true
names = ["value"]
dtype = "float64"
"""


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # stats of 1e185
def test_a_big_endian_cdr_header_is_reported_and_cdr_little_endian_decodes_it(
    tmp_path: Path,
) -> None:
    values = [0.0, 3.3, 6.6, 9.9, 13.2]
    rec = write_float64(tmp_path / "pj.mcap", {"/good": values, "/unmapped": values})
    res = ingest([rec], _map(tmp_path, FLOAT64_MAP), tmp_path / "a", IngestOptions(workers=0))
    entry = res.report["files"][0]
    assert entry["cdr_big_endian"] == {"/good": "CDR_BE header: decoded big-endian"}
    assert any("/good: its CDR header says big-endian" in w for w in entry["warnings"])
    assert big_endian_as_is(res.report) == ["/good"]
    state = DatasetReader(res.output).table(["observation.state"]).column(0).to_pylist()
    assert abs(np.ravel(state)[1]) > 1e100  # garbage: what the header says
    fixed = 'cdr_little_endian = ["/good"]\n' + FLOAT64_MAP
    res = ingest([rec], _map(tmp_path, fixed), tmp_path / "b", IngestOptions(workers=1))
    entry = res.report["files"][0]
    assert entry["cdr_big_endian"] == {
        "/good": "CDR_BE header: decoded little-endian (cdr_little_endian)"
    }
    assert entry["warnings"] == [] and big_endian_as_is(res.report) == []
    state = DatasetReader(res.output).table(["observation.state"]).column(0).to_pylist()
    assert np.ravel(state).tolist() == pytest.approx(values)


def test_a_value_error_on_a_big_endian_topic_hints_at_cdr_little_endian(tmp_path: Path) -> None:
    rec = write_float64(tmp_path / "pj.mcap", {"/good": [0.0, 3.3]})
    as_float32 = FLOAT64_MAP.replace('dtype = "float64"\n', "")
    with pytest.raises(
        SourceError,
        match=r"topic /good: field data: 1\.9\d*e\+185 at log_time \d+ does not fit float32 .*; "
        r"note: the CDR header of /good says big-endian \(rare in ROS 2\): if its payload is "
        r"little-endian, list it in the topic map's cdr_little_endian instead$",
    ):
        ingest([rec], _map(tmp_path, as_float32), tmp_path / "ds", IngestOptions(workers=0))
    assert not (tmp_path / "ds").exists()


def test_cdr_little_endian_on_a_ros1_bag_is_one_error_naming_map_and_key(tmp_path: Path) -> None:
    bag = write_ros1(tmp_path / "t.bag", turtle_messages(1.0))
    tmap = _map(tmp_path, 'cdr_little_endian = ["/turtle1/cmd_vel"]\n' + TURTLE_MAP)
    with pytest.raises(
        TopicMapError,
        match=rf"^{re.escape(str(tmap))}: cdr_little_endian: topic /turtle1/cmd_vel of "
        r".*t\.bag: a ROS 1 bag has no CDR header",
    ):
        ingest([bag], tmap, tmp_path / "ds", IngestOptions(workers=0))

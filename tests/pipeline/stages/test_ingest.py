"""Tests of dockrl.pipeline.stages.ingest: MCAP files -> LeRobot v3.0 dataset."""

from __future__ import annotations

import json
import re
import tomllib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.sidecar import EpisodeProvenance
from dockrl.datasets.recordings.topic_map import parse_topic_map
from dockrl.errors import (
    DockrlError,
    EncodingError,
    McapFormatError,
    OutputExistsError,
    PipelineError,
    SourceError,
    SyncError,
    TopicMapError,
)
from dockrl.pipeline.stages.ingest import IngestOptions, expand_inputs, ingest
from dockrl.pipeline.stages.ingest_read import file_events
from dockrl.pipeline.stages.ingest_report import default_report_path
from tests.corruption import CORRUPTION, corrupt
from tests.mcap_builders import (
    WRITERS,
    Msg,
    docking_messages,
    frame_image,
    topic_map_toml,
    write_json,
    write_ros2,
)


def _map(tmp_path: Path, flavor: str = "ros2", **kw: object) -> Path:
    path = tmp_path / f"map-{flavor}.toml"
    path.write_text(topic_map_toml(flavor, **kw))  # type: ignore[arg-type]
    return path


def _recordings(
    tmp_path: Path, flavor: str = "ros2", lengths: tuple[int, ...] = (4, 6, 5)
) -> list[Path]:
    write = WRITERS[flavor]
    out = []
    for i, n in enumerate(lengths):
        out.append(
            write(tmp_path / f"rec-{i}.mcap", docking_messages(n, start=10**18 + i * 10**12))
        )
    return out


@pytest.mark.parametrize("flavor", sorted(WRITERS))
def test_ingest_writes_dataset_metadata_and_report(tmp_path: Path, flavor: str) -> None:
    files = _recordings(tmp_path, flavor)
    res = ingest(
        files, _map(tmp_path, flavor), tmp_path / "ds", IngestOptions(workers=0, image_mode=True)
    )
    reader = DatasetReader(res.output)
    assert reader.num_episodes == 3 and reader.num_frames == 15
    assert reader.info.fps == 10 and reader.info.robot_type == "nao"
    assert reader.info.features["action_index"].names == ["F", "B", "L", "R", "TL", "TR"]
    assert reader.info.features["action"].names == ["F", "B", "L", "R", "TL", "TR"]  # one-hot
    assert reader.info.features["observation.state"].names == (
        ["x", "y", "z"] if flavor == "protobuf" else ["d", "phi", "alpha"]
    )
    ep = reader.episode(1)
    assert ep.task == "dock forward"
    assert ep.frames["action_index"].ravel().tolist() == [0, 1, 2, 3, 4, 5]
    np.testing.assert_array_equal(ep.frames["action"], np.eye(6))
    np.testing.assert_allclose(ep.frames["observation.state"][:, 0], 100.0 - 10 * np.arange(6))
    assert ep.frames["next.done"].ravel().tolist() == [False] * 5 + [True]
    assert ep.frames["next.success"].ravel().tolist() == [False] * 5 + [True]
    assert ep.frames["next.reward"].ravel().tolist() == [0.0] * 5 + [1.0]
    images = ep.frames["observation.images.head"]
    assert images.shape == (6, 16, 24, 3)
    np.testing.assert_array_equal(images[3], frame_image(3))
    meta = reader.metadata
    assert meta["version"] == 3 and meta["layout"] == 3
    assert meta["actions"] == ["F", "B", "L", "R", "TL", "TR"]
    want = EpisodeProvenance(source_file=str(files[2]), file_episode=0)
    assert reader.sidecar.episodes[2] == want
    assert meta["topic_map"]["fps"] == 10
    assert meta["runs"]["ingest"]["frames"] == 15
    assert res.report_path == default_report_path(tmp_path / "ds")
    report = json.loads(res.report_path.read_text())
    assert report == res.report
    assert [f["path"] for f in report["files"]] == [str(f) for f in files]
    assert [f["frames"] for f in report["files"]] == [4, 6, 5]
    assert [f["episode_indices"] for f in report["files"]] == [[0], [1], [2]]
    assert report["files"][0]["sync_age_s"]["/perception/state"]["p95"] == pytest.approx(0.001)
    assert report["summary"]["files_ok"] == 3 and report["summary"]["dropped"] == {}


def test_video_mode_with_x264(tmp_path: Path) -> None:
    msgs = docking_messages(5, camera=(64, 96))
    write_ros2(tmp_path / "a.mcap", msgs)
    res = ingest(
        [tmp_path / "a.mcap"],
        _map(tmp_path),
        tmp_path / "ds",
        IngestOptions(workers=0, video_codec="libx264"),
    )
    reader = DatasetReader(res.output)
    assert reader.info.features["observation.images.head"].dtype == "video"
    frames = reader.episode(0).frames["observation.images.head"]
    assert frames.shape == (5, 64, 96, 3)
    err = np.abs(frames[2].astype(int) - frame_image(2, 64, 96).astype(int)).mean()
    assert err < 6.0


def test_results_identical_whatever_workers(tmp_path: Path) -> None:
    files = _recordings(tmp_path, "json", (3, 5, 4, 2))
    tables, images = [], []
    for workers in (0, 1, 3):
        res = ingest(
            files,
            _map(tmp_path, "json"),
            tmp_path / f"ds{workers}",
            IngestOptions(workers=workers, image_mode=True),
        )
        reader = DatasetReader(res.output)
        tables.append(reader.table())
        images.append([reader.episode(i).frames["observation.images.head"] for i in range(4)])
        assert [reader.metadata["episodes"][str(i)]["source_file"] for i in range(4)] == [
            str(f) for f in files
        ]
    assert tables[0].equals(tables[1]) and tables[0].equals(tables[2])
    for a, b in zip(images[0], images[2], strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.slow
def test_ray_executor_writes_the_same_dataset(tmp_path: Path, ray_session: object) -> None:
    files = _recordings(tmp_path, "json", (3, 2, 4))
    local = ingest(
        files, _map(tmp_path, "json"), tmp_path / "local", IngestOptions(workers=0, image_mode=True)
    )
    ray = ingest(
        files,
        _map(tmp_path, "json"),
        tmp_path / "ray",
        IngestOptions(workers=2, image_mode=True, executor="ray"),
    )
    a, b = DatasetReader(local.output), DatasetReader(ray.output)
    assert a.table().equals(b.table())
    assert a.metadata["episodes"] == b.metadata["episodes"]
    with pytest.raises(PipelineError, match="unknown executor 'dask'"):
        ingest(files, _map(tmp_path, "json"), tmp_path / "x", IngestOptions(executor="dask"))
    assert not (tmp_path / "x").exists()


def test_directory_inputs_are_sorted(tmp_path: Path) -> None:
    d = tmp_path / "recs"
    (d / "sub").mkdir(parents=True)
    write_json(d / "b.mcap", docking_messages(2))
    write_json(d / "a.mcap", docking_messages(3))
    write_json(d / "sub" / "c.mcap", docking_messages(4))
    assert [p.name for p in expand_inputs([d])] == ["a.mcap", "b.mcap", "c.mcap"]
    res = ingest(
        [d], _map(tmp_path, "json"), tmp_path / "ds", IngestOptions(workers=0, image_mode=True)
    )
    assert [e.length for e in DatasetReader(res.output).episodes] == [3, 2, 4]


def test_expand_inputs_errors(tmp_path: Path) -> None:
    with pytest.raises(SourceError, match=r"nope: no such file or directory"):
        expand_inputs([tmp_path / "nope"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(SourceError, match=r"empty: directory holds no recording \(\.mcap"):
        expand_inputs([tmp_path / "empty"])
    f = write_json(tmp_path / "a.mcap", docking_messages(1))
    with pytest.raises(SourceError, match=r"a\.mcap: given more than once"):
        expand_inputs([f, tmp_path / "a.mcap"])
    with pytest.raises(SourceError, match=r"inputs: no recording given"):
        expand_inputs([])


# --- bad input: fail (nothing written) / skip (reported) ---------------------------
def _empty(p: Path) -> None:
    p.write_bytes(b"")


def _not_mcap(p: Path) -> None:
    p.write_text("hello")


def _truncated(p: Path) -> None:
    write_ros2(p, docking_messages(4))
    p.write_bytes(p.read_bytes()[:-100])


def _unknown_encoding(p: Path) -> None:
    write_json(p, docking_messages(3), message_encoding="cbor")


def _missing_topic(p: Path) -> None:
    write_ros2(p, docking_messages(3, camera=None))


def _nan_state(p: Path) -> None:
    write_ros2(p, docking_messages(3, state=lambda k: (float("nan"), 0.0, 0.0)))


def _decreasing(p: Path) -> None:  # out of order and unindexed: cannot be sorted
    msgs = docking_messages(3)
    last = Msg(msgs[0].topic, msgs[0].log_time, msgs[0].kind, msgs[0].value)
    write_ros2(p, [*msgs, last], indexed=False)


def _empty_episode(p: Path) -> None:
    msgs = [m for m in docking_messages(3) if m.topic != "/perception/state"]
    late = Msg(
        "/perception/state",
        msgs[-1].log_time + 1,
        "state",
        dict.fromkeys(["d", "phi", "alpha"], 1.0),
    )
    write_ros2(p, [*msgs, late])  # no state before any action: every frame is dropped


def _bad_image(p: Path) -> None:
    msgs = docking_messages(3, image_kind="jpeg")
    last = max(i for i, m in enumerate(msgs) if m.topic == "/camera/head/image_raw")
    bad = {"format": "jpeg", "data": "AAAA" * 8}
    msgs[last] = Msg(msgs[last].topic, msgs[last].log_time, "dict", bad)
    write_json(p, msgs)


BAD: list[tuple[str, Callable[[Path], None], type[DockrlError], str]] = [
    ("empty", _empty, McapFormatError, r"bad\.mcap: empty file"),
    ("not-mcap", _not_mcap, McapFormatError, r"bad\.mcap: not an MCAP file"),
    ("truncated", _truncated, McapFormatError, r"bad\.mcap: truncated MCAP"),
    ("encoding", _unknown_encoding, EncodingError, r"bad\.mcap: topic .*: unknown message enc"),
    ("topic", _missing_topic, TopicMapError, r"bad\.mcap: topic /camera/head/image_raw: mapped"),
    ("nan", _nan_state, SourceError, r"bad\.mcap: topic /perception/state: field d: nan"),
    ("times", _decreasing, SyncError, r"bad\.mcap: topic .*: log_time \d+ is before"),
    ("empty-episode", _empty_episode, SyncError, r"bad\.mcap: episode 0 .*empty episode"),
]


@pytest.mark.parametrize(("label", "make", "err", "match"), BAD, ids=[b[0] for b in BAD])
def test_bad_file_fails_before_anything_is_written(
    tmp_path: Path, label: str, make: Callable[[Path], None], err: type[DockrlError], match: str
) -> None:
    good = write_ros2(tmp_path / "good.mcap", docking_messages(3))
    make(tmp_path / "bad.mcap")
    flavor_map = _map(tmp_path, "ros2")
    with pytest.raises(err, match=match):
        ingest([good, tmp_path / "bad.mcap"], flavor_map, tmp_path / "ds", IngestOptions(workers=0))
    assert not (tmp_path / "ds").exists()
    assert not default_report_path(tmp_path / "ds").exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".ds")] == []


@pytest.mark.parametrize(("label", "make", "err", "match"), BAD[:5], ids=[b[0] for b in BAD[:5]])
def test_skip_leaves_bad_file_out_with_reason(
    tmp_path: Path, label: str, make: Callable[[Path], None], err: type[DockrlError], match: str
) -> None:
    good = write_ros2(tmp_path / "good.mcap", docking_messages(3))
    make(tmp_path / "bad.mcap")
    res = ingest(
        [tmp_path / "bad.mcap", good],
        _map(tmp_path),
        tmp_path / "ds",
        IngestOptions(workers=2, on_error="skip", image_mode=True),
    )
    assert DatasetReader(res.output).num_episodes == 1
    bad_entry, good_entry = res.report["files"]
    assert bad_entry["status"] == "skipped" and good_entry["status"] == "ok"
    assert re.search(match, bad_entry["error"])
    assert bad_entry["episode_indices"] == [] and good_entry["episode_indices"] == [0]
    assert res.report["summary"]["files_skipped"] == 1
    assert DatasetReader(res.output).metadata["episodes"]["0"]["source_file"] == str(good)


@pytest.mark.slow
def test_undecodable_image_fails_or_is_skipped_after_restart(tmp_path: Path) -> None:
    _bad_image(tmp_path / "bad.mcap")
    good = write_json(tmp_path / "good.mcap", docking_messages(3, image_kind="jpeg"))
    tm = _map(tmp_path, "json")
    inputs = [good, tmp_path / "bad.mcap", good.with_name("good2.mcap")]
    write_json(inputs[2], docking_messages(2, image_kind="jpeg"))
    for workers in (0, 2):
        with pytest.raises(EncodingError, match=r"bad\.mcap: topic /camera/head/image_raw: .*jpeg"):
            ingest(inputs, tm, tmp_path / f"ds{workers}", IngestOptions(workers=workers))
        assert not (tmp_path / f"ds{workers}").exists()
        # the bad image is the file's last frame: its first frames were written, so the
        # write restarts without the file
        res = ingest(
            inputs, tm, tmp_path / f"ds{workers}", IngestOptions(workers=workers, on_error="skip")
        )
        reader = DatasetReader(res.output)
        assert [e.length for e in reader.episodes] == [3, 2]
        assert [f["status"] for f in res.report["files"]] == ["ok", "skipped", "ok"]
        assert [f["episode_indices"] for f in res.report["files"]] == [[0], [], [1]]
        assert reader.metadata["episodes"]["1"]["source_file"] == str(inputs[2])


def test_image_size_must_agree_across_files(tmp_path: Path) -> None:
    a = write_json(tmp_path / "a.mcap", docking_messages(2, camera=(16, 24)))
    b = write_json(tmp_path / "b.mcap", docking_messages(2, camera=(8, 8)))
    tm = _map(tmp_path, "json")
    with pytest.raises(EncodingError, match=r"b\.mcap: topic /camera/head/image_raw: image size"):
        ingest([a, b], tm, tmp_path / "ds", IngestOptions(workers=0))
    res = ingest(
        [a, b], tm, tmp_path / "ds", IngestOptions(workers=0, on_error="skip", image_mode=True)
    )
    assert res.report["summary"]["files_skipped"] == 1


def test_all_files_bad_in_skip_mode(tmp_path: Path) -> None:
    _empty(tmp_path / "x.mcap")
    with pytest.raises(SourceError, match=r"x\.mcap: no input file could be ingested"):
        ingest(
            [tmp_path / "x.mcap"], _map(tmp_path), tmp_path / "ds", IngestOptions(on_error="skip")
        )


def test_bad_parameters(tmp_path: Path) -> None:
    f = write_json(tmp_path / "a.mcap", docking_messages(2))
    tm = _map(tmp_path, "json")
    with pytest.raises(PipelineError, match=r"on_error: expected one of"):
        ingest([f], tm, tmp_path / "ds", IngestOptions(on_error="ignore"))
    with pytest.raises(PipelineError, match=r"workers: expected an integer >= 0"):
        ingest([f], tm, tmp_path / "ds", IngestOptions(workers=-1))
    with pytest.raises(PipelineError, match=r"video_codec: expected one of"):
        ingest([f], tm, tmp_path / "ds", IngestOptions(video_codec="mjpeg"))
    with pytest.raises(TopicMapError, match=r"missing\.toml: no such topic map"):
        ingest([f], tmp_path / "missing.toml", tmp_path / "ds")


def test_options_are_checked_when_built() -> None:
    # before any input is looked at: one line naming the field
    with pytest.raises(PipelineError, match=r"^workers: expected an integer >= 0, got True"):
        IngestOptions(workers=True)
    with pytest.raises(PipelineError, match=r"^encoder_threads: expected an integer >= 1, got 0"):
        IngestOptions(encoder_threads=0)
    with pytest.raises(PipelineError, match=r"^executor: unknown executor 'dask'"):
        IngestOptions(executor="dask")
    with pytest.raises(SourceError, match=r"^ros_distro: unknown ROS 2 distribution 'rolling2'"):
        IngestOptions(ros_distro="rolling2")
    assert IngestOptions(encoder_threads=2, ros_distro="jazzy").ros_distro == "jazzy"


# --- fuzz: corrupted recordings through the whole read path ------------------------
_SEED: dict[str, bytes] = {}


def test_fuzz_file_events_yield_only_dockrl_errors(tmp_path: Path) -> None:
    """A corrupted recording's events are frames or one-line DockrlErrors (no wrapped bug);
    the error event is reached both for files the reader refuses to open and for files
    it opens whose messages then fail to read (counted apart by where the MCAP reader
    alone fails: a reader that let damage past its header checks fails the count)."""
    errors = {"open": 0, "messages": 0, "decode": 0}

    @settings(max_examples=40, deadline=None, derandomize=True)
    @given(ops=st.lists(CORRUPTION, min_size=1, max_size=3))
    def one(ops: list[tuple[str, float, float]]) -> None:
        if "b" not in _SEED:
            msgs = docking_messages(5, camera=(4, 6), image_kind="png")
            _SEED["b"] = write_ros2(tmp_path / "seed.mcap", msgs, chunk_size=1024).read_bytes()
        path = tmp_path / "fuzz.mcap"
        path.write_bytes(corrupt(_SEED["b"], ops, block=256))
        tm = parse_topic_map(tomllib.loads(topic_map_toml("ros2")), "map")
        for kind, payload in file_events(str(path), tm):
            if kind == "error":
                assert isinstance(payload, DockrlError) and "\n" not in str(payload)
                assert not isinstance(payload, PipelineError), payload  # not a wrapped bug
                errors[_failing_phase(path)] += 1

    one()
    assert errors["open"] > 0 and errors["messages"] > 0, errors  # measured: 32 and 3


def _failing_phase(path: Path) -> str:
    """Where the MCAP reader alone fails on ``path``: ``open`` (magic, header, summary),
    ``messages`` (a chunk, a record) or neither (``decode``: a message's contents)."""
    from dockrl.datasets.recordings.mcap import McapSource

    try:
        src = McapSource(path)
    except DockrlError:
        return "open"
    with src:
        try:
            for _ in src.iter_messages(src.channels):
                pass
        except DockrlError:
            return "messages"
    return "decode"


def test_existing_output_needs_overwrite(tmp_path: Path) -> None:
    f = write_json(tmp_path / "a.mcap", docking_messages(2))
    tm = _map(tmp_path, "json")
    (tmp_path / "ds").mkdir()
    (tmp_path / "ds" / "keep.txt").write_text("x")
    with pytest.raises(OutputExistsError, match=r"ds: already exists \(pass overwrite=True"):
        ingest([f], tm, tmp_path / "ds", IngestOptions(workers=0))
    assert (tmp_path / "ds" / "keep.txt").exists()
    res = ingest(
        [f], tm, tmp_path / "ds", IngestOptions(workers=0, overwrite=True, image_mode=True)
    )
    assert DatasetReader(res.output).num_frames == 2
    assert not (tmp_path / "ds" / "keep.txt").exists()

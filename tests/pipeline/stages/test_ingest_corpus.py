"""The real-recordings corpus through `dockrl ingest` (read in place, never copied).

Every corpus input either ingests with its map under ``tests/corpus_maps/``
(``tests/corpus_cases.py``) or fails with one line naming the file and the
reason: exit code 1, no traceback, nothing written. The lerobot load of the
ingested ones is in the interop batch (tests/datasets/test_lerobot_interop.py).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from dockrl.cli import main
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.recordings.model import find_recordings
from tests.corpus_cases import CASES, Case


def test_every_corpus_input_has_a_case(corpus: Path) -> None:
    inputs = find_recordings([corpus])
    assert sorted(str(p.relative_to(corpus)) for p in inputs) == sorted(CASES)
    files = {p for p in corpus.rglob("*") if p.is_file() and p.name != "SOURCES.md"}
    covered = {f for p in inputs for f in ([p] if p.is_file() else p.rglob("*")) if f.is_file()}
    assert files == covered and len(files) == 40  # every file of the corpus, once


def _run(path: Path, case: Case, out: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    argv = ["ingest", str(path), "--topic-map", str(case.map_path), "--out", str(out)]
    try:
        main([*argv, "--workers", "0", "--video-codec", "libx264"])
        code = 0
    except SystemExit as exit_:
        code = int(exit_.code or 0)
    return code, capsys.readouterr().err


@pytest.mark.parametrize("rel", sorted(CASES))
def test_corpus_input_ingests_or_fails_in_one_line(
    corpus: Path, tmp_path: Path, rel: str, capsys: pytest.CaptureFixture[str]
) -> None:
    case = CASES[rel]
    path = corpus / rel
    out = tmp_path / "ds"
    code, err = _run(path, case, out, capsys)
    if case.error is None:
        assert code == 0, err
        reader = DatasetReader(out)
        assert reader.num_frames == case.frames
        assert reader.num_episodes == case.episodes
        state = reader.table(["observation.state"]).column(0).to_pylist()
        assert len(state) == case.frames
        return
    lines = err.strip().splitlines()
    assert code == 1
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"dockrl: error: {path}"), lines[0]
    assert re.search(case.error, lines[0]), lines[0]
    assert not out.exists() and not (tmp_path / "ds.ingest-report.json").exists()
    assert list(tmp_path.iterdir()) == []  # nothing written, not even a temporary


def _arrays(corpus: Path, tmp_path: Path, rel: str) -> dict[str, np.ndarray]:
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest

    res = ingest(
        [corpus / rel],
        CASES[rel].map_path,
        tmp_path / rel.replace("/", "_"),
        IngestOptions(workers=0),
    )
    ep = DatasetReader(res.output).episode(0)
    return {k: ep.frames[k] for k in ("observation.state", "action")}


@pytest.mark.parametrize(
    ("ros1", "ros2"),
    [
        ("ros1-bag-evo-tf/tf_example.bag", "ros2-db3-evo-tf"),  # rosbags' conversion of it
        ("ros2-db3-rosbag2-cdr-test", "ros2-mcap-rosbag2-cdr-test"),  # db3 and mcap twins
        # the db3's Log decoded by name (typestore_types), the mcap's with its own schema
        ("ros2-db3-rosbag2-talker", "ros2-mcap-rosbag2-talker"),
    ],
)
def test_twin_recordings_give_the_same_frames(
    corpus: Path, tmp_path: Path, ros1: str, ros2: str
) -> None:
    a, b = _arrays(corpus, tmp_path, ros1), _arrays(corpus, tmp_path, ros2)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])


# --- the traps, one test each ------------------------------------------------------
def _ingest_error(path: Path, text: str, tmp_path: Path) -> str:
    from dockrl.errors import DockrlError
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest

    (tmp_path / "m.toml").write_text(text)
    with pytest.raises(DockrlError) as info:
        ingest([path], tmp_path / "m.toml", tmp_path / "ds", IngestOptions(workers=0))
    assert not (tmp_path / "ds").exists()
    return str(info.value)


def test_bad_schema_topic_mapped_is_one_line_naming_topic_and_schema(
    corpus: Path, tmp_path: Path
) -> None:
    path = corpus / "ros2-mcap-plotjuggler-tests/test_bad_schema.mcap"
    text = CASES["ros2-mcap-plotjuggler-tests/test_bad_schema.mcap"].map_path.read_text()
    err = _ingest_error(path, text.replace("/good/data", "/bad/data"), tmp_path)
    assert re.search(r"topic /bad/data: cannot use schema 'broken_msgs/Garbage'", err), err


def test_declared_topic_without_messages_mapped_is_an_error(corpus: Path, tmp_path: Path) -> None:
    path = corpus / "ros2-mcap-plotjuggler-tests/test_empty_channel.mcap"
    text = CASES["ros2-mcap-plotjuggler-tests/test_empty_channel.mcap"].map_path.read_text()
    err = _ingest_error(path, text.replace("/active/status", "/inactive/placeholder"), tmp_path)
    assert "topic /inactive/placeholder: mapped in the topic map but has no messages" in err


def test_publish_time_is_not_the_clock(corpus: Path, tmp_path: Path) -> None:
    from dockrl.datasets.recordings.open import open_recording

    path = corpus / "ros2-mcap-plotjuggler-tests/test_publish_vs_log_time.mcap"
    with open_recording(path) as rec:
        times = [m.log_time for m in rec.iter_messages(["/sensor/value"])]
    assert times == sorted(times) and len(times) == 50
    assert times[1] - times[0] == 100_000_000  # log times, 10 Hz


def test_talker_db3_stub_definition_fails_pointing_to_typestore_types(
    corpus: Path, tmp_path: Path
) -> None:
    text = CASES["ros2-db3-rosbag2-talker"].map_path.read_text()
    text = text.replace('typestore_types = ["rcl_interfaces/msg/Log"]\n', "")
    err = _ingest_error(corpus / "ros2-db3-rosbag2-talker", text, tmp_path)
    assert re.search(
        r"topic /rosout: cannot decode the message at log_time 1585866235112411371: "
        r"SerdeError: the recording's own definition does not fit \(if it is wrong, "
        r"typestore_types can name the type",
        err,
    ), err


def test_empty_image_schema_decodes_with_the_humble_typestore(corpus: Path, tmp_path: Path) -> None:
    from dockrl.datasets.recordings.open import open_recording
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest

    path = corpus / "ros2-mcap-nosummary-image/sample.mcap"
    with open_recording(path) as rec:
        msgs = [(m.log_time, m.decode()) for m in rec.iter_messages(["/camera/image"])]
    assert [(m.format, m.header.frame_id, len(m.data)) for _, m in msgs] == [
        ("png", "camera", 70)
    ] * 3
    assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in msgs] == [
        t for t, _ in msgs
    ]
    # without the camera (its first PNG is corrupt) the file ingests, and the report says how
    text = CASES["ros2-mcap-nosummary-image/sample.mcap"].map_path.read_text()
    (tmp_path / "m.toml").write_text(text.split("[cameras.cam]")[0])
    res = ingest([path], tmp_path / "m.toml", tmp_path / "ds", IngestOptions(workers=0))
    assert res.summary["frames"] == 3
    assert res.report["files"][0]["decoded_with"] == {
        "/camera/image": "sensor_msgs/msg/CompressedImage of the ROS 2 humble typestore "
        "(the recording carries no message definition)"
    }


def test_a_damaged_png_is_one_line_on_stderr_and_no_libpng_chatter(
    corpus: Path, tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    path = corpus / "ros2-mcap-nosummary-image/sample.mcap"
    case = CASES["ros2-mcap-nosummary-image/sample.mcap"]
    with pytest.raises(SystemExit) as exc:
        main(["ingest", str(path), "--topic-map", str(case.map_path), "--out", str(tmp_path / "d")])
    assert exc.value.code == 1
    err = capfd.readouterr().err  # file-descriptor level: libpng writes there itself
    assert "libpng" not in err
    assert [line for line in err.splitlines() if line.strip()] == [
        f"dockrl: error: {path}: topic /camera/image: log_time 1779174000000000000: "
        "cannot decode the png image (70 bytes): chunk IDAT at byte 33: CRC mismatch"
    ]
    assert not (tmp_path / "d").exists()


def test_service_events_decode_to_consistent_requests_and_responses(corpus: Path) -> None:
    from dockrl.datasets.recordings.open import open_recording

    path = corpus / "ros2-mcap-rosbag2-services/topics_and_services.mcap"
    with open_recording(path) as rec:
        events = [m.decode() for m in rec.iter_messages(["/add_two_ints/_service_event"])]
    assert [(e.info.event_type, e.info.sequence_number) for e in events] == [
        (1, 1),
        (2, 1),
        (1, 2),
        (2, 2),
        (1, 3),
        (2, 3),
    ]  # REQUEST_RECEIVED then RESPONSE_SENT, per call
    requests = [(e.request[0].a, e.request[0].b) for e in events[0::2]]
    sums = [e.response[0].sum for e in events[1::2]]
    assert requests == [(1, 3), (2, 3), (3, 3)] and sums == [a + b for a, b in requests]
    assert all(len(e.response) == 0 for e in events[0::2])
    assert all(len(e.request) == 0 for e in events[1::2])


# --- PlotJuggler's test files: a big-endian CDR header over little-endian payloads -------
PJ = "ros2-mcap-plotjuggler-tests/"
PJ_BIG_ENDIAN = {  # file -> its mapped topics, every one with header 00 00 (CDR_BE)
    "test_bad_schema.mcap": ["/good/data"],
    "test_empty_channel.mcap": ["/active/data", "/active/status"],
    "test_large_file.mcap": ["/bulk/data"],
    "test_publish_vs_log_time.mcap": ["/sensor/value"],
    "test_unsupported_encoding.mcap": ["/ros2/data"],
}


@pytest.mark.parametrize("name", sorted(PJ_BIG_ENDIAN))
def test_plotjuggler_maps_decode_little_endian_as_written(
    corpus: Path, tmp_path: Path, name: str
) -> None:
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest

    case = CASES[PJ + name]
    res = ingest([corpus / PJ / name], case.map_path, tmp_path / "ds", IngestOptions(workers=0))
    entry = res.report["files"][0]
    assert entry["cdr_big_endian"] == {
        t: "CDR_BE header: decoded little-endian (cdr_little_endian)" for t in PJ_BIG_ENDIAN[name]
    }
    assert entry["warnings"] == []
    ep = DatasetReader(res.output).episode(0)
    values = np.concatenate([ep.frames["observation.state"], ep.frames["action"]], axis=None)
    assert np.isfinite(values).all() and np.abs(values).max() <= 40  # sines, small ramps
    assert ep.frames["observation.state"].dtype == np.float32  # no float64 needed


def test_plotjuggler_values_are_the_intended_ones(corpus: Path, tmp_path: Path) -> None:
    bad_schema = _arrays(corpus, tmp_path, PJ + "test_bad_schema.mcap")
    np.testing.assert_allclose(
        bad_schema["observation.state"][:5, 0], [0.0, 3.3, 6.6, 9.9, 13.2], rtol=1e-6
    )
    large = _arrays(corpus, tmp_path, PJ + "test_large_file.mcap")["observation.state"][:, 0]
    assert len(large) == 1000 and np.isfinite(large).all()
    assert -1.0 <= large.min() < -0.99 and 0.99 < large.max() <= 1.0  # one sine period
    np.testing.assert_allclose(large[:3], [0.0, np.sin(0.05), np.sin(0.1)], atol=1e-6)


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # stats of 1e308
@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")  # ... and NaN
def test_without_cdr_little_endian_the_report_flags_the_topic(corpus: Path, tmp_path: Path) -> None:
    from dockrl.pipeline.stages.ingest import ingest

    text = CASES[PJ + "test_large_file.mcap"].map_path.read_text()
    text = text.replace('cdr_little_endian = ["/bulk/data"]\n', "")
    # as float32 the garbage (up to 1.7e308, NaN) is an error that names the cause
    err = _ingest_error(corpus / PJ / "test_large_file.mcap", text, tmp_path)
    assert err.endswith(
        "note: the CDR header of /bulk/data says big-endian (rare in ROS 2): if its payload is "
        "little-endian, list it in the topic map's cdr_little_endian instead"
    ), err
    # as float64 with allow_nan (the old workaround) it ingests, and the report says why
    old_way = 'max_age = 0.01\ndtype = "float64"\nallow_nan = true\n'
    loose = text.replace("max_age = 0.01\n", old_way)
    (tmp_path / "loose.toml").write_text(loose)
    res = ingest([corpus / PJ / "test_large_file.mcap"], tmp_path / "loose.toml", tmp_path / "d")
    entry = res.report["files"][0]
    assert entry["cdr_big_endian"] == {"/bulk/data": "CDR_BE header: decoded big-endian"}
    assert entry["warnings"] == [
        "topic /bulk/data: its CDR header says big-endian, as decoded (rare in ROS 2; if its "
        "values look wrong, list it in the topic map's cdr_little_endian)"
    ]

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
from dockrl.datasets.reader import DatasetReader
from dockrl.datasets.recording import find_recordings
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
    from dockrl.pipeline.stages.ingest import ingest

    res = ingest([corpus / rel], CASES[rel].map_path, tmp_path / rel.replace("/", "_"), workers=0)
    ep = DatasetReader(res.output).episode(0)
    return {k: ep.frames[k] for k in ("observation.state", "action")}


@pytest.mark.parametrize(
    ("ros1", "ros2"),
    [
        ("ros1-bag-evo-tf/tf_example.bag", "ros2-db3-evo-tf"),  # rosbags' conversion of it
        ("ros2-db3-rosbag2-cdr-test", "ros2-mcap-rosbag2-cdr-test"),  # db3 and mcap twins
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
    from dockrl.pipeline.stages.ingest import ingest

    (tmp_path / "m.toml").write_text(text)
    with pytest.raises(DockrlError) as info:
        ingest([path], tmp_path / "m.toml", tmp_path / "ds", workers=0)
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
    from dockrl.datasets.sources import open_recording

    path = corpus / "ros2-mcap-plotjuggler-tests/test_publish_vs_log_time.mcap"
    with open_recording(path) as rec:
        times = [m.log_time for m in rec.iter_messages(["/sensor/value"])]
    assert times == sorted(times) and len(times) == 50
    assert times[1] - times[0] == 100_000_000  # log times, 10 Hz

"""The refine output directory: where a run may go, its layout and its paths."""

from __future__ import annotations

import pytest

from dockrl.errors import OutputExistsError, PipelineError
from dockrl.pipeline.refine.outdir import (
    check_out_dir,
    fresh,
    iter_dir,
    read_json,
    recording_under,
    relative,
)


def test_check_out_dir_continues_a_run_starts_in_empty_and_refuses_the_rest(tmp_path):
    assert check_out_dir(tmp_path / "missing") == tmp_path / "missing"
    (tmp_path / "empty").mkdir()
    assert check_out_dir(tmp_path / "empty") == tmp_path / "empty"
    run = tmp_path / "run"
    run.mkdir()
    (run / "state.json").write_text("{}")
    (run / "report.md").write_text("r")
    assert check_out_dir(run) == run  # a refine run: continued
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(OutputExistsError, match=rf"^{other}: already exists and is not a refine"):
        check_out_dir(other)
    (tmp_path / "afile").write_text("x")
    with pytest.raises(OutputExistsError, match=r"afile: already exists .* --overwrite"):
        check_out_dir(tmp_path / "afile")
    assert check_out_dir(other, overwrite=True) == other
    assert (other / "notes.txt").read_text() == "mine"  # checked only: Refiner.run replaces


def test_fresh_removes_a_directory_or_a_file(tmp_path):
    (tmp_path / "d" / "sub").mkdir(parents=True)
    (tmp_path / "f").write_text("x")
    assert fresh(tmp_path / "d") == tmp_path / "d" and not (tmp_path / "d").exists()
    assert fresh(tmp_path / "f") == tmp_path / "f" and not (tmp_path / "f").exists()
    assert fresh(tmp_path / "none") == tmp_path / "none"


def test_paths_inside_out_are_relative(tmp_path):
    out = tmp_path / "out"
    assert relative(iter_dir(out, "takeover", 1) / "policy", out) == (
        "arms/takeover/iteration-1/policy"
    )
    assert relative(tmp_path / "base", out) == str(tmp_path / "base")  # outside: absolute


def test_recording_under_is_relative_for_the_loops_own_files_only(tmp_path):
    out = tmp_path / "out"
    own = out / "takeover" / "iteration-1" / "recordings" / "r.mcap"
    assert recording_under(own, out) == {"recording": "takeover/iteration-1/recordings/r.mcap"}
    assert recording_under(tmp_path / "mine" / "r.mcap", out) == {}  # --add: kept as given


def test_read_json_names_a_missing_or_invalid_file(tmp_path):
    with pytest.raises(
        PipelineError, match=r"state.json: no such refine run file \(not a refine output"
    ):
        read_json(tmp_path / "state.json")
    (tmp_path / "bad.json").write_text("{\n nope")
    with pytest.raises(PipelineError, match=r"bad.json: line 2: not valid JSON"):
        read_json(tmp_path / "bad.json")
    (tmp_path / "ok.json").write_text('{"a": [1]}')
    assert read_json(tmp_path / "ok.json") == {"a": [1]}

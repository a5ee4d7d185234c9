"""Tests of the ``dockrl evaluate`` command."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from dockrl.cli import app, main
from tests.pipeline.stages.test_evaluate import constant_policy


def test_evaluate_prints_counts_and_writes_files(tmp_path: Path) -> None:
    pol = constant_policy("dock-forward", "F", tmp_path / "pol")
    res = CliRunner().invoke(
        app,
        [
            "evaluate", str(pol), "--env", "dock-forward", "--episodes", "3", "--seed", "2",
            "--json", str(tmp_path / "s.json"), "--out", str(tmp_path / "ev"),
            "--plot-episodes", "0,1",
        ],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    s = json.loads((tmp_path / "s.json").read_text())
    assert f"success         {s['success']} / 3" in res.output
    assert f"aborted         {s['aborted']} / 3" in res.output
    assert (tmp_path / "ev" / "fig8_episode_1.png").exists()
    lines = (tmp_path / "ev" / "trajectories.jsonl").read_text().splitlines()
    assert len(lines) == 3
    assert json.loads(lines[0])["actions"][0] == "F"
    assert str(tmp_path / "ev" / "fig8_episode_0.png") in res.output


def test_evaluate_bad_plot_list_is_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pol = constant_policy("dock-forward", "F", tmp_path / "pol")
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", str(pol), "--env", "dock-forward", "--episodes", "1",
              "--plot-episodes", "a"])  # fmt: skip
    assert exc.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "dockrl: error: --plot-episodes: 'a' is not an episode index (like 0,3,5 or 2-4)"
    ]
    # the CLI names its flags (the library says plot_episodes / out_dir)
    for extra, line in (
        (["--plot-episodes", "0"], "--plot-episodes: needs --out DIR for the PNG files"),
        (["--plot-episodes", "0,3", "--out", str(tmp_path / "ev")],
         "--plot-episodes: [3] outside the 1 evaluated"),
    ):  # fmt: skip
        with pytest.raises(SystemExit):
            main(["evaluate", str(pol), "--env", "dock-forward", "--episodes", "1", *extra])
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"dockrl: error: {line}")
    assert not (tmp_path / "ev").exists()


def test_evaluate_starts_file(tmp_path: Path) -> None:
    pol = constant_policy("dock-forward", "F", tmp_path / "pol")
    starts = tmp_path / "starts.json"
    starts.write_text(json.dumps([[0.40, 0.0, 3.14159], [0.35, 0.05, 3.0]]))
    res = CliRunner().invoke(
        app,
        ["evaluate", str(pol), "--env", "dock-forward", "--episodes", "3", "--starts",
         str(starts), "--out", str(tmp_path / "ev")],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    lines = (tmp_path / "ev" / "trajectories.jsonl").read_text().splitlines()
    got = [json.loads(x)["start"][:2] for x in lines]
    assert [[round(v, 6) for v in p] for p in got] == [[0.4, 0.0], [0.35, 0.05], [0.4, 0.0]]


def test_evaluate_bad_starts_file(tmp_path: Path) -> None:
    from dockrl.errors import PipelineError
    from dockrl.pipeline.stages.evaluate import load_start_list

    bad = tmp_path / "s.json"
    bad.write_text('[["a"]]')
    with pytest.raises(PipelineError, match=r"s.json: starts: expected a non-empty JSON list"):
        load_start_list(bad)
    bad.write_text("[")
    with pytest.raises(PipelineError, match=r"s.json: line 1: not valid JSON"):
        load_start_list(bad)
    with pytest.raises(PipelineError, match=r"nope.json: no such start-pose file"):
        load_start_list(tmp_path / "nope.json")

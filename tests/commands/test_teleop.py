"""Tests of the ``dockrl teleop-sim`` command."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest
from click.testing import CliRunner
from mcap_ros2.reader import read_ros2_messages

from dockrl.cli import app, main


def test_teleop_sim_writes_mcap_topic_map_and_report(tmp_path: Path) -> None:
    out = tmp_path / "demos"
    res = CliRunner().invoke(
        app, ["teleop-sim", "--env", "dock-forward", "--episodes", "2", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    report = json.loads((out / "teleop_report.json").read_text())
    assert f"{report['kept']} of 2 demonstrations kept" in res.output
    assert str(out / "topic_map.toml") in res.output
    files = sorted(out.glob("*.mcap"))
    assert len(files) == report["kept"] >= 1
    tmap = tomllib.loads((out / "topic_map.toml").read_text())
    topics = {m.channel.topic for m in read_ros2_messages(str(files[0]))}
    assert {tmap["state"]["topic"], tmap["action"]["topic"], tmap["success"]["topic"]} <= topics


def test_teleop_sim_starts_file(tmp_path: Path) -> None:
    starts = tmp_path / "starts.json"
    starts.write_text(json.dumps([[0.40, 0.10, 1.5708]]))
    out = tmp_path / "d"
    res = CliRunner().invoke(
        app, ["teleop-sim", "--env", "dock-backward", "--starts", str(starts), "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    report = json.loads((out / "teleop_report.json").read_text())
    assert report["attempts"] == 1
    assert report["episodes"][0]["start"][:2] == [0.40, 0.10]


def test_teleop_sim_bad_starts_is_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    starts = tmp_path / "starts.json"
    starts.write_text("[[1, 2]]")
    with pytest.raises(SystemExit) as exc:
        main(
            ["teleop-sim", "--env", "dock-forward", "--starts", str(starts), "--out", str(tmp_path)]
        )
    assert exc.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "starts.json: starts[0]: expected 3 finite numbers" in err[0]


def test_teleop_sim_with_nothing_kept_says_so(tmp_path: Path) -> None:
    starts = tmp_path / "far.json"
    starts.write_text("[[9.0, 9.0, 0.0]]")
    args = ["teleop-sim", "--env", "dock-forward", "--out", str(tmp_path / "d")]
    res = CliRunner().invoke(app, [*args, "--starts", str(starts)])
    assert res.exit_code == 0, res.output
    assert "0 of 3 demonstrations kept, 3 discarded (aborted:workspace: 3); none kept" in res.output
    assert "nan" not in res.output


@pytest.mark.parametrize(
    ("extra", "code", "message"),
    [
        ([], 1, "dockrl: error: --episodes: required without --starts"),
        (
            ["--episodes", "1", "--seed", "-1"],
            1,
            "dockrl: error: --seed: must be an integer >= 0 or None, got -1",
        ),
        (["--starts", "EMPTY"], 1, "{EMPTY}: starts: expected a non-empty JSON list"),
        (["--episodes", "1", "--operator-noise", "1.5"], 2, "Invalid value for '--operator-noise'"),
        (["--episodes", "1", "--end-on", "never"], 2, "Invalid value for '--end-on'"),
    ],
)
def test_teleop_sim_flag_errors_name_the_flag(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], code: int, message: str
) -> None:
    empty = tmp_path / "empty.json"
    empty.write_text("[]")
    extra = [str(empty) if a == "EMPTY" else a for a in extra]
    with pytest.raises(SystemExit) as exc:
        main(["teleop-sim", "--env", "dock-forward", "--out", str(tmp_path / "d"), *extra])
    assert exc.value.code == code
    err = capsys.readouterr().err
    assert message.replace("{EMPTY}", str(empty)) in err
    assert not (tmp_path / "d").exists() or not any((tmp_path / "d").iterdir())

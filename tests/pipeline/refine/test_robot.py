"""A robot without a simulator: evaluate from recorded runs, refine from their outcomes.

MCAP recordings stand in for the robot (tests/mcap_builders.py): demonstrations
along one corridor of the state space (phi ~ +0.9), runs that succeed on it,
fail on it (never docked) or fail off it (phi ~ -0.9, where nothing was learnt).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import pytest
from click.testing import CliRunner

from dockrl.cli import app, main
from dockrl.datasets.hub.store import Hub
from dockrl.pipeline.stages.discretize import discretize_dataset
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from dockrl.pipeline.stages.robot_runs import evaluate_runs
from dockrl.pipeline.stages.train import TrainConfig, train_policy
from dockrl.training.runtime import load
from tests.mcap_builders import docking_messages, topic_map_toml, write_ros2

SPEC = """
name = "line"
[[variables]]
name = "d"
component = "d"
range = [0.0, 100.0]
bins = 10
[[variables]]
name = "phi"
component = "phi"
range = [-1.0, 1.0]
bins = 10
[[variables]]
name = "alpha"
component = "alpha"
range = [-1.0, 1.0]
bins = 2
[actions]
names = ["F", "B", "L", "R", "TL", "TR"]
"""
STEPS = 6


def on_path(k: int) -> tuple[float, float, float]:
    return (95.0 - 15.0 * k, 0.9, 0.5)


def off_path(k: int) -> tuple[float, float, float]:
    return (95.0 - 15.0 * k, -0.9, 0.5)


def _run(path: Path, state: Callable[[int], tuple[float, float, float]], docked: bool) -> Path:
    msgs = docking_messages(STEPS, camera=None, state=state, actions=lambda k: "F", docked=docked)
    return write_ros2(path, msgs)


@pytest.fixture(scope="module")
def robot(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("robot")
    (root / "map.toml").write_text(topic_map_toml(camera=False))
    (root / "spec.toml").write_text(SPEC)
    demos = [_run(root / f"demo-{i}.mcap", on_path, True) for i in range(3)]
    ingest(demos, root / "map.toml", root / "raw", IngestOptions(workers=0))
    discretize_dataset(root / "raw", root / "base", root / "spec.toml", coverage=False)
    train_policy(root / "base", root / "policy", TrainConfig(trials=30))
    runs = root / "runs"
    runs.mkdir()
    _run(runs / "a-ok.mcap", on_path, True)
    _run(runs / "b-lost.mcap", off_path, False)
    _run(runs / "c-stuck.mcap", on_path, False)
    return {"root": root, "map": root / "map.toml", "base": root / "base",
            "policy": root / "policy", "runs": runs}  # fmt: skip


def test_the_policy_runs_outside_dockrl_and_knows_where_it_learnt(robot):
    pol = load(robot["policy"])
    assert pol.act(on_path(1)) == "F"
    assert not pol.unlearnt(on_path(1))
    assert pol.unlearnt(off_path(0))


def test_evaluate_runs_gives_the_outcome_table_with_intervals(robot, tmp_path):
    res = CliRunner().invoke(
        app,
        [
            "evaluate",
            str(robot["policy"]),
            "--runs",
            str(robot["runs"]),
            "--topic-map",
            str(robot["map"]),
            "--out",
            str(tmp_path / "eval"),
        ],
        catch_exceptions=False,
    )
    assert res.exit_code == 0, res.output
    assert "success         1 / 3  (33.3%, 95% CI 6.1-79.2%)" in res.output
    assert "aborted         2 / 3" in res.output
    assert "aborted by: no success 2" in res.output
    summary = json.loads((tmp_path / "eval" / "summary.json").read_text())
    assert summary["success"] == 1 and summary["episodes"] == 3
    assert summary["mean_steps_success"] == STEPS
    runs = [json.loads(line) for line in (tmp_path / "eval" / "runs.jsonl").open()]
    by_name = {Path(r["file"]).name: r for r in runs}
    assert by_name["a-ok.mcap"]["outcome"] == "success"
    assert by_name["b-lost.mcap"]["first_unlearnt_frame"] == 0
    assert by_name["c-stuck.mcap"]["first_unlearnt_frame"] is None


def test_success_from_a_reward_threshold(robot, tmp_path):
    runs = tmp_path / "runs"
    runs.mkdir()
    for name, n in (("short", 3), ("long", 8)):  # rewards 0, 0.5, 1.0, ... per step
        write_ros2(runs / f"{name}.mcap", docking_messages(n, camera=None, docked=None,
                   state=on_path, reward=True))  # fmt: skip
    tmap = tmp_path / "map.toml"
    tmap.write_text(topic_map_toml(camera=False, success=False,
                    extra='[reward]\ntopic = "/reward"\nfield = "data"\n'))  # fmt: skip
    out = evaluate_runs(robot["policy"], [runs], tmap, reward_threshold=10.0)
    assert out.summary["success"] == 1  # 0.5 * (0 + ... + 7) = 14 >= 10 > 1.5
    with pytest.raises(Exception, match=r"map.toml: success: missing \(robot runs are scored"):
        evaluate_runs(robot["policy"], [runs], tmap)


def _error(args: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """The CLI's one error line for ``args`` (exit 1)."""
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_bad_runs_are_one_line_errors_and_write_nothing(robot, tmp_path, capsys):
    no_success = tmp_path / "nosuccess"
    no_success.mkdir()
    # the recording has no /docked topic at all
    write_ros2(no_success / "run.mcap", docking_messages(STEPS, camera=None, docked=None))
    out = tmp_path / "eval"
    args = ["evaluate", str(robot["policy"]), "--runs", str(no_success), "--topic-map",
            str(robot["map"]), "--out", str(out)]  # fmt: skip
    line = _error(args, capsys)
    assert "run.mcap: topic /docked: mapped in the topic map but not in the recording" in line
    assert not out.exists()
    bad_map = tmp_path / "bad.toml"
    bad_map.write_text(
        topic_map_toml(camera=False).replace('["d", "phi", "alpha"]', '["d", "phi"]')
    )
    line = _error([*args[:5], str(bad_map)], capsys)
    assert "bad.toml: state: components ['d', 'phi'] are not the policy's state" in line
    line = _error(["evaluate", str(robot["policy"]), "--runs", str(robot["runs"])], capsys)
    assert "--runs and --topic-map: give both" in line
    line = _error(["evaluate", str(robot["policy"])], capsys)
    assert "--episodes: needed (or --runs DIR --topic-map MAP" in line
    assert not out.exists()


def _refine(robot: dict[str, Path], out: Path, hub: Path, *extra: str) -> list[str]:
    return ["refine", str(robot["base"]), "--out", str(out), "--hub", str(hub), *extra]


def test_refine_from_robot_runs_requests_takeovers_adds_demos_and_asks_for_new_runs(
    robot, tmp_path
):
    out, hub = tmp_path / "refine", tmp_path / "hub"
    runner = CliRunner()
    first = _refine(
        robot, out, hub, "--runs", str(robot["runs"]), "--topic-map", str(robot["map"]),
        "--operator", "human", "--iterations", "1", "--demos-per-iteration", "2",
        "--trials", "30", "--repo", "lab/robot",
    )  # fmt: skip
    res = runner.invoke(app, first, catch_exceptions=False)
    assert res.exit_code == 0, res.output
    assert "takeover iteration 0:" in res.output and "success 1/3" in res.output
    request = out / "requests" / "iteration-1.json"
    assert f"requested demonstrations: {request}" in res.output
    req = json.loads(request.read_text())
    assert req["pose_names"] == ["d", "phi", "alpha"]
    items = {Path(r["run"]).name: r for r in req["requests"]}
    assert sorted(items) == ["b-lost.mcap", "c-stuck.mcap"]
    lost, stuck = items["b-lost.mcap"], items["c-stuck.mcap"]
    # the lost run is taken over where it entered unlearnt states (its start) ...
    assert lost["provenance"]["reason"] == "unlearnt" and lost["frame"] == 0
    assert lost["pose"] == pytest.approx({"d": 95.0, "phi": -0.9, "alpha": 0.5}, abs=1e-5)
    # ... the stuck one 3 frames (--takeover-back) before its end
    assert stuck["provenance"]["reason"] == "before-failure" and stuck["frame"] == STEPS - 1 - 3
    assert stuck["pose"]["d"] == pytest.approx(95.0 - 15.0 * (STEPS - 4))

    # the operator demonstrates from the lost run's state (and one more)
    demos = tmp_path / "demos"
    demos.mkdir()
    files = [_run(demos / f"{r['id']}.mcap", off_path, True) for r in req["requests"]]
    res = runner.invoke(app, [*_refine(robot, out, hub), "--add", *map(str, files)],
                        catch_exceptions=False)  # fmt: skip
    assert res.exit_code == 0, res.output
    policy1 = out / "arms" / "takeover" / "iteration-1" / "policy"
    assert f"run this policy on the robot and record the runs: {policy1}" in res.output
    rev = Hub(hub).resolve("lab/robot@takeover-iteration-1")
    assert sorted(rev.inputs) == sorted(f.name for f in files)
    assert not load(policy1).unlearnt(off_path(0))  # the new policy learnt the lost corridor
    assert load(policy1).act(off_path(1)) == "F"

    runs2 = tmp_path / "runs2"
    runs2.mkdir()
    _run(runs2 / "a.mcap", on_path, True)
    _run(runs2 / "b.mcap", off_path, True)
    res = runner.invoke(app, [*_refine(robot, out, hub), "--runs", str(runs2)],
                        catch_exceptions=False)  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "stopped: target success 0.9 reached (takeover 1)" in res.output
    data = json.loads((out / "report.json").read_text())
    rows = data["sections"][1]["tables"][0]["rows"]
    assert [(r["iteration"], r["success"], r["n_eval"]) for r in rows] == [(0, 1, 3), (1, 2, 2)]
    assert rows[1]["demos_added"] == 2


def test_refine_from_robot_runs_refuses_bad_combinations(robot, tmp_path, capsys):
    out, hub = tmp_path / "r", tmp_path / "h"
    base = _refine(robot, out, hub, "--runs", str(robot["runs"]), "--topic-map", str(robot["map"]))
    # --operator sim (the default): there is no simulator to record in
    assert "--runs: robot runs take --operator human and no --env" in _error(base, capsys)
    line = _error([*base, "--operator", "human", "--arms", "takeover,failed-starts"], capsys)
    assert "--arms takeover,failed-starts: robot runs refine one arm" in line
    line = _error([*_refine(robot, out, hub, "--runs", str(robot["runs"])),
                   "--operator", "human"], capsys)  # fmt: skip
    assert "--topic-map: needed with --runs" in line
    assert "--env: needed (or --runs RUNS --topic-map MAP" in _error(
        _refine(robot, out, hub), capsys
    )
    assert not out.exists()

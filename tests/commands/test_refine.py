"""`dockrl refine` end to end in the docking simulator (analytic perception, tiny settings)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from dockrl.cli import app
from dockrl.datasets.hub.store import Hub
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.pipeline.stages.discretize import discretize_dataset
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("refine-base")
    rep = record_demonstrations("dock-forward", root / "rec", TeleopOptions(n_episodes=3, seed=0))
    ingest(rep.files, rep.topic_map, root / "raw", IngestOptions(workers=0))
    return discretize_dataset(root / "raw", root / "base", "dock-forward", coverage=False).output


def _args(base: Path, out: Path, hub: Path, *extra: str) -> list[str]:
    return [
        "refine", str(base), "--env", "dock-forward", "--iterations", "1",
        "--demos-per-iteration", "2", "--eval-episodes", "6", "--target-success", "1.0",
        "--trials", "30", "--cells", "2,2,1", "--out", str(out), "--hub", str(hub),
        "--repo", "lab/dock", *extra,
    ]  # fmt: skip


@pytest.mark.slow
def test_refine_in_simulation_commits_iterations_and_writes_the_report(base, tmp_path):
    out, hub_dir = tmp_path / "out", tmp_path / "hub"
    res = CliRunner().invoke(app, _args(base, out, hub_dir), catch_exceptions=False)
    assert res.exit_code == 0, res.output
    assert "stopped: iteration budget 1 used" in res.output
    assert str(out / "report.html") in res.output
    assert "takeover demos to 1:" in res.output

    data = json.loads((out / "report.json").read_text())
    arms = data["sections"][0]["tables"][0]["rows"]
    assert [a["arm"] for a in arms] == ["takeover", "random"]
    rows = data["sections"][1]["tables"][0]["rows"]
    assert [(r["arm"], r["iteration"]) for r in rows] == [
        ("takeover", 0), ("random", 0), ("takeover", 1), ("random", 1),
    ]  # fmt: skip
    hub = Hub(hub_dir)
    t1 = hub.resolve("lab/dock@takeover-iteration-1")
    c1 = hub.resolve("lab/dock@random-iteration-1")
    assert rows[2]["revision"] == f"lab/dock@{t1.short}"
    assert rows[3]["revision"] == f"lab/dock@{c1.short}"
    assert t1.stage == "refine" and t1.params["arm"] == "takeover"
    assert list(t1.parents) == [hub.resolve(rows[0]["revision"]).id]
    # both arms got the same number of new demonstrations, and the dataset grew by it
    added = rows[2]["demos_added"]
    assert added == rows[3]["demos_added"] and 1 <= added <= 2
    assert rows[2]["episodes"] == rows[0]["episodes"] + added
    taken = DatasetReader(hub.materialize(rows[2]["revision"]))
    assert taken.num_episodes == rows[2]["episodes"]
    # take-over provenance in meta/dockrl.json: strategy, evaluation episode and step, pose
    eps = taken.sidecar.episodes
    assert all(eps[i].origin == "refine" for i in range(rows[0]["episodes"], rows[2]["episodes"]))
    new = [eps[i].extra["refine"] for i in range(rows[0]["episodes"], rows[2]["episodes"])]
    evaluation = json.loads((out / "arms/takeover/iteration-0/evaluation.json").read_text())
    for prov in new:
        assert prov["strategy"] == "takeover" and prov["iteration"] == 1
        path = evaluation["paths"][str(prov["episode"])]
        assert evaluation["outcomes"][prov["episode"]] != "success"
        assert prov["pose"] == path["poses"][prov["step"]]
        assert prov["reason"] in ("unlearnt", "before-failure")
    # every evaluation ran on the same held-out starts with the same seed
    assert len({r["eval_seed"] for r in rows}) == 1
    starts = [
        json.loads((out / f"arms/{a}/iteration-{k}/evaluation.json").read_text())["poses"]
        for a in ("takeover", "random")
        for k in (0, 1)
    ]
    assert all(s == starts[0] for s in starts)
    for r in rows:
        assert r["success"] + r["false_positive"] + r["aborted"] == r["n_eval"] == 6
        assert 0.0 < r["coverage"] < 1.0
    assert rows[2]["control_arm"] == "random" and "diff_ci" in rows[2]

    names = {f["name"] for s in data["sections"] for f in s["figures"]}
    assert {"success-vs-demos", "coverage-base", "coverage-takeover", "coverage-random"} <= names
    assert {"receptive-field-base", "receptive-field-takeover", "receptive-field-random"} <= names
    assert "takeover-poses" in names
    captions = [f["caption"] for s in data["sections"] for f in s["figures"]]
    assert all("lab/dock@" in c for c in captions)  # every figure names its revision
    page = (out / "report.html").read_text()
    srcs = re.findall(r'src="([^"]*)"', page)
    assert len(srcs) == len(names) and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "| takeover | 1 | lab/dock@" in (out / "report.md").read_text()

    # a second run on the same repo gets branches and tags of its own (it failed at its
    # first commit before: the branch head was no ancestor of the base, the tags existed)
    out2 = tmp_path / "out2"
    res = CliRunner().invoke(app, _args(base, out2, hub_dir), catch_exceptions=False)
    assert res.exit_code == 0, res.output
    assert "this one's tags and branches start with 'run2-'" in res.output
    second = json.loads((out2 / "state.json").read_text())["config"]["params"]["run"]
    assert second["tag_prefix"] == "run2-"
    assert hub.resolve("lab/dock@run2-takeover-iteration-1").stage == "refine"
    assert hub.resolve("lab/dock@takeover-iteration-1").id == t1.id  # the first run's, kept
    # continuing the second run (here: already done) keeps its names, no third set
    res = CliRunner().invoke(app, _args(base, out2, hub_dir), catch_exceptions=False)
    assert res.exit_code == 0, res.output
    assert not any(t.startswith("run3-") for t in hub.tags("lab/dock"))


@pytest.mark.slow
def test_refine_with_a_human_operator_requests_takeovers_then_adds_recordings(base, tmp_path):
    out, hub_dir = tmp_path / "out", tmp_path / "hub"
    runner = CliRunner()
    args = _args(base, out, hub_dir, "--operator", "human", "--strategy", "takeover")
    res = runner.invoke(app, args, catch_exceptions=False)
    assert res.exit_code == 0, res.output
    request = out / "requests" / "iteration-1.json"
    assert f"requested demonstrations: {request}" in res.output
    req = json.loads(request.read_text())
    assert [r["id"] for r in req["requests"]] == [
        "iteration-1-takeover-00",
        "iteration-1-takeover-01",
    ]
    assert req["pose_names"] == ["x", "y", "yaw"]
    for r in req["requests"]:
        assert set(r["perceived_state"]) == {"d", "phi", "alpha"}
        picture = request.parent / r["picture"]
        assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert r["provenance"]["pose"] == [r["pose"][k] for k in ("x", "y", "yaw")]

    # the "operator" records from the requested take-over poses
    poses = [tuple(r["pose"].values()) for r in req["requests"]]
    rec = record_demonstrations(
        "dock-forward", tmp_path / "rec", TeleopOptions(starts=poses, seed=1)
    )
    assert rec.files
    files = []
    for f, e in zip(rec.files, [e for e in rec.episodes if e["file"]], strict=True):
        named = f.with_name(f"iteration-1-takeover-{e['start_index']:02d}.mcap")
        f.rename(named)
        files.append(str(named))
    # the run's settings come from DIR/state.json: repeat only dataset, env, out, hub
    again = ["refine", str(base), "--env", "dock-forward", "--out", str(out), "--hub", str(hub_dir)]
    res = runner.invoke(app, [*again, "--add", *files], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    assert "stopped: iteration budget 1 used" in res.output
    data = json.loads((out / "report.json").read_text())
    rows = data["sections"][1]["tables"][0]["rows"]
    assert [r["iteration"] for r in rows] == [0, 1]
    assert rows[1]["demos_added"] == len(files)
    rev = Hub(hub_dir).resolve("lab/dock@takeover-iteration-1")
    assert sorted(rev.inputs) == sorted(Path(f).name for f in files)
    assert rev.params["run"]["operator"] == "human" and rev.params["run"]["trials"] == 30
    side = DatasetReader(Hub(hub_dir).materialize(rows[1]["revision"])).sidecar
    last = side.episodes[rows[1]["episodes"] - 1].extra["refine"]
    assert last["request"].startswith("iteration-1-takeover-") and "step" in last


def test_refine_errors_are_one_line(base, tmp_path, capsys):
    from dockrl.cli import main

    runner = CliRunner()
    res = runner.invoke(app, [*_args(base, tmp_path / "o", tmp_path / "h"), "stray.mcap"])
    assert "stray.mcap: unexpected argument (recordings go after --add)" in str(res.exception)
    res = runner.invoke(app, _args(base, tmp_path / "o", tmp_path / "h", "--cells", "4,x"))
    assert "--cells: '4,x': expected comma-separated integers" in str(res.exception)
    res = runner.invoke(app, _args(base, tmp_path / "o", tmp_path / "h", "--target-success", "2"))
    assert "refine: target_success: out of range" in str(res.exception)
    res = runner.invoke(app, _args(base, tmp_path / "o", tmp_path / "h", "--arms", "x,random"))
    assert "refine: arms: x: unknown strategy" in str(res.exception)
    args = _args(base, tmp_path / "o", tmp_path / "h", "--strategy", "random", "--arms", "takeover")
    res = runner.invoke(app, args)
    assert "--strategy random and --arms takeover: give one of them" in str(res.exception)
    res = runner.invoke(app, _args(base, tmp_path / "o", tmp_path / "h", "--workers", "0"))
    assert res.exit_code == 2 and "Invalid value for '--workers'" in res.output  # before any work
    missing = tmp_path / "nope"
    with pytest.raises(SystemExit) as exc:
        main(_args(missing, tmp_path / "o", tmp_path / "h")[:])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert err.startswith("dockrl: error: ") and "nope" in err and err.count("\n") == 1
    res = runner.invoke(app, _args(base, tmp_path / "o2", tmp_path / "h", "--add", "x.mcap"))
    assert "state.json: no such refine run file" in str(res.exception)


@pytest.mark.slow
def test_refine_refuses_a_non_empty_out_that_is_not_a_refine_run(base, tmp_path, capsys):
    from dockrl.cli import main

    out, hub_dir = tmp_path / "out", tmp_path / "hub"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(SystemExit) as exc:
        main(_args(base, out, hub_dir))
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert err == (
        f"dockrl: error: {out}: already exists and is not a refine run (no state.json); "
        "pass overwrite=True / --overwrite to replace it\n"
    )
    assert (out / "notes.txt").read_text() == "mine" and not (hub_dir / "repos").exists()
    res = CliRunner().invoke(app, _args(base, out, hub_dir, "--overwrite", "--add", "x.mcap"))
    assert "--add and --overwrite: give one of them" in str(res.exception)
    args = _args(base, out, hub_dir, "--overwrite", "--iterations", "0")
    res = CliRunner().invoke(app, args, catch_exceptions=False)
    assert res.exit_code == 0, res.output
    assert "stopped: iteration budget 0 used" in res.output
    assert not (out / "notes.txt").exists() and (out / "state.json").is_file()
    assert (out / "report.html").is_file()


def test_refine_rejects_a_dataset_of_other_actions_before_any_work(tmp_path):
    from dockrl.experiments.table1 import Table1Config, write_teleop_dataset

    grid = write_teleop_dataset(tmp_path / "grid", Table1Config())
    res = CliRunner().invoke(app, _args(grid, tmp_path / "o", tmp_path / "h"))
    assert res.exit_code == 1
    assert str(res.exception) == (
        f"{grid}: meta/dockrl.json: actions: ['UP', 'DOWN', 'LEFT', 'RIGHT'] are not the "
        "dock-forward actions ('F', 'B', 'L', 'R', 'TL', 'TR')"
    )
    assert not (tmp_path / "h" / "repos").exists()  # nothing committed, nothing trained

"""The refinement loop with fake stages: a 2-D world where every episode walks
in a straight line from its start to the goal G; a state is learnt when a
demonstrated path passed within RADIUS of it, and an episode succeeds when
every state on its path is learnt."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dockrl.errors import OutputExistsError, PipelineError
from dockrl.pipeline.refine.failure_regions import Workspace
from dockrl.pipeline.refine.loop import (
    RANDOM,
    TAKEOVER,
    DatasetSummary,
    EpisodeOutcomes,
    EpisodePath,
    RefineConfig,
    Refiner,
    RefineStages,
    Request,
    load_config,
)
from dockrl.pipeline.refine.outdir import check_out_dir
from dockrl.progress import ProgressEvent

WS = Workspace(("x", "y"), (0.0, 0.0), (1.0, 1.0))
GOAL = np.array([0.5, 1.0])
STEPS = 5


def line(start: np.ndarray) -> np.ndarray:
    """The STEPS + 1 states of a walk from ``start`` to the goal."""
    t = np.linspace(0.0, 1.0, STEPS + 1)[:, None]
    return np.asarray(start, dtype=float)[None, :] * (1 - t) + GOAL[None, :] * t


class FakeWorld:
    def __init__(self, radius: float = 0.25, fail_above: float = 2.0) -> None:
        self.radius = radius
        self.fail_above = fail_above  # the operator cannot demonstrate from x > fail_above
        self.commits: list[tuple[str, str, str | None, dict]] = []
        self.evals: list[tuple[int, np.ndarray | None]] = []
        self.trained: list[Path] = []
        self.merged: list[dict] = []

    @staticmethod
    def points_of(dataset: Path) -> np.ndarray:
        data = json.loads((dataset / "points.json").read_text())
        return np.asarray(data, dtype=float).reshape(-1, 2)

    @staticmethod
    def write(dataset: Path, points: np.ndarray) -> Path:
        dataset.mkdir(parents=True, exist_ok=True)
        (dataset / "points.json").write_text(json.dumps(np.asarray(points).tolist()))
        return dataset

    @classmethod
    def base(cls, path: Path, starts) -> Path:
        pts = np.concatenate([line(np.asarray(s, dtype=float)) for s in starts])
        return cls.write(path, pts)

    def train(self, dataset: Path, out: Path, seed: int) -> Path:
        self.trained.append(dataset)
        return self.write(out, self.points_of(dataset))

    def evaluate(self, policy: Path, n: int, seed: int, poses) -> EpisodeOutcomes:
        self.evals.append((seed, None if poses is None else np.asarray(poses)))
        learnt = self.points_of(policy)
        starts = WS.sample_uniform(n, np.random.default_rng(seed)) if poses is None else poses
        outcomes, paths = [], {}
        for i, s in enumerate(starts):
            walk = line(s)
            dist = np.min(np.linalg.norm(walk[:, None, :] - learnt[None], axis=2), axis=1)
            unlearnt = tuple(bool(d > self.radius) for d in dist)
            ok = not any(unlearnt)
            outcomes.append("success" if ok else ("false_positive" if s[0] > 0.5 else "aborted"))
            if not ok:
                paths[i] = EpisodePath(walk, walk.copy(), ("F",) * STEPS, unlearnt)
        return EpisodeOutcomes(
            np.asarray(starts), tuple(outcomes), (STEPS,) * n, np.asarray(starts), paths
        )

    def collect(self, requests, out: Path, seed: int):
        out.mkdir(parents=True, exist_ok=True)
        files = []
        for i, r in enumerate(requests):
            if r.pose[0] > self.fail_above:
                continue
            f = out / f"demo-{i}.mcap"
            f.write_text(json.dumps(list(r.pose)))
            files.append((f, i))
        return files

    def ingest(self, files, reference: Path, out: Path) -> Path:
        walks = [line(np.array(json.loads(Path(f).read_text()))) for f in files]
        return self.write(out, np.concatenate(walks))

    def discretize(self, dataset: Path, reference: Path, out: Path) -> Path:
        return self.write(out, self.points_of(dataset))

    def merge(self, base: Path, add: Path, out: Path, provenance: dict) -> Path:
        self.merged.append(provenance)
        return self.write(out, np.concatenate([self.points_of(base), self.points_of(add)]))

    def summarize(self, dataset: Path) -> DatasetSummary:
        s = self.points_of(dataset)
        cells = {tuple(c) for c in np.floor(s * 5).astype(int).tolist()}
        return DatasetSummary(len(s) // (STEPS + 1), len(s), len(cells) / 25)

    def commit(self, dataset: Path, arm: str, tag: str, parent, lineage) -> str:
        self.commits.append((arm, tag, parent, lineage))
        return f"rev{len(self.commits)}-{arm}"

    @staticmethod
    def describe(request: Request, path, stem: Path) -> dict:
        if path is None:
            return {}
        stem.parent.mkdir(parents=True, exist_ok=True)
        pic = stem.with_suffix(".png")
        pic.write_bytes(b"png")
        return {"picture": pic.name, "steps_before": int(request.provenance["step"])}

    def stages(self, *, human: bool = False) -> RefineStages:
        return RefineStages(
            train=self.train,
            evaluate=self.evaluate,
            ingest=self.ingest,
            discretize=self.discretize,
            merge=self.merge,
            summarize=self.summarize,
            commit=self.commit,
            workspace=WS,
            collect=None if human else self.collect,
            describe=self.describe,
        )


def _base(tmp_path: Path, starts) -> Path:
    return FakeWorld.base(tmp_path / "base", starts)


def test_stops_when_every_arm_reaches_the_target(tmp_path):
    world = FakeWorld(radius=2.0)  # every state is learnt
    cfg = RefineConfig(iterations=5, demos_per_iteration=3, eval_episodes=10, target_success=0.9)
    result = Refiner(world.stages(), cfg, tmp_path / "out").run(_base(tmp_path, [[0.5, 0.5]]), "r0")
    assert result.status == "done"
    assert result.stop_reason.startswith("target success 0.9 reached (takeover 1, random 1)")
    assert [(r["arm"], r["iteration"]) for r in result.rows] == [("takeover", 0), ("random", 0)]
    assert world.commits == []
    assert len(world.trained) == 1  # both arms share the base revision: trained once
    assert result.demos_to_target(TAKEOVER) == result.demos_to_target(RANDOM) == 0


def test_stops_at_iteration_budget_with_tags_and_lineage_per_arm(tmp_path):
    world = FakeWorld(radius=0.01)  # target never reached
    cfg = RefineConfig(iterations=2, demos_per_iteration=2, eval_episodes=8, cells=(3, 3))
    refiner = Refiner(world.stages(), cfg, tmp_path / "out")
    events: list[ProgressEvent] = []
    refiner.progress = events.append
    result = refiner.run(_base(tmp_path, [[0.1, 0.1]]), "r0")
    assert result.stop_reason == "iteration budget 2 used"
    counted = [(e.stage, e.unit, e.done, e.total) for e in events if e.counted]
    assert counted == [("refine", "iterations", k, 2) for k in (0, 1, 2)]
    steps = [e.message for e in events if not e.counted]
    assert steps[:2] == [
        "takeover: training on r0 (iteration 0)",
        "takeover: evaluating 8 episodes (iteration 0)",
    ]
    assert "random: recording 2 demonstrations (iteration 1)" in steps
    assert [r["iteration"] for r in result.arm_rows(TAKEOVER)] == [0, 1, 2]
    assert [r["demos_added"] for r in result.arm_rows(TAKEOVER)] == [0, 2, 4]
    tags = [(arm, tag) for arm, tag, _, _ in world.commits]
    assert tags == [
        ("takeover", "iteration-1"),
        ("random", "iteration-1"),
        ("takeover", "iteration-2"),
        ("random", "iteration-2"),
    ]
    _, _, parent, lineage = world.commits[2]
    assert parent == "rev1-takeover" and lineage["parent"] == "rev1-takeover"
    assert lineage["stage"] == "refine" and lineage["params"]["iteration"] == 2
    assert lineage["params"]["strategy"] == "takeover" and len(lineage["params"]["poses"]) == 2
    assert len(lineage["inputs"]) == 2
    assert result.arm_rows(TAKEOVER)[2]["revision"] == "rev3-takeover"
    assert result.demos_to_target(TAKEOVER) is None


def test_stops_at_demo_budget_with_a_partial_last_batch(tmp_path):
    world = FakeWorld(radius=0.01)
    cfg = RefineConfig(iterations=10, demos_per_iteration=2, eval_episodes=5, max_demos=3)
    result = Refiner(world.stages(), cfg, tmp_path / "out").run(_base(tmp_path, [[0.1, 0.1]]), "r0")
    assert result.stop_reason == "demonstration budget 3 used"
    assert [r["demos_added"] for r in result.arm_rows(RANDOM)] == [0, 2, 3]
    assert result.arm_rows(RANDOM)[-1]["episodes"] == 4


def test_every_evaluation_uses_the_same_held_out_starts_and_seed(tmp_path):
    world = FakeWorld(radius=0.15)
    cfg = RefineConfig(
        iterations=3,
        demos_per_iteration=4,
        eval_episodes=30,
        arms=("takeover", "failed-starts", "random"),
        stop_at_target=False,
    )
    result = Refiner(world.stages(), cfg, tmp_path / "out").run(_base(tmp_path, [[0.1, 0.1]]), "r0")
    seeds = {s for s, _ in world.evals}
    assert len(seeds) == 1 and len(world.evals) == 1 + 3 * 3  # base once, then 3 arms x 3
    first = world.evals[0][1]
    assert first is None  # the first evaluation draws the held-out starts ...
    held = result.outcomes(TAKEOVER, 0).poses
    assert held is not None and held.shape == (30, 2)
    for _, poses in world.evals[1:]:  # ... every later one re-uses them
        assert np.array_equal(poses, held)
    for arm in cfg.arms:
        rows = result.arm_rows(arm)
        assert [r["demos_added"] for r in rows] == [0, 4, 8, 12]
        assert len({r["eval_seed"] for r in rows}) == 1
        assert np.array_equal(result.outcomes(arm, 3).starts, held)
    # the paired difference to the control arm is on every other arm's rows
    t3 = result.arm_rows(TAKEOVER)[3]
    c3 = result.arm_rows(RANDOM)[3]
    assert "diff_vs_control" not in c3
    assert t3["control_arm"] == "random"
    assert t3["diff_vs_control"] == pytest.approx(t3["success_rate"] - c3["success_rate"])
    a, c = result.outcomes(TAKEOVER, 3).outcomes, result.outcomes(RANDOM, 3).outcomes
    wins = sum(x == "success" and y != "success" for x, y in zip(a, c, strict=True))
    assert t3["diff_wins"] == wins
    # the interval is Newcombe's paired one over these very episode pairs (the metric
    # itself is checked against Newcombe's published examples in its doctest)
    from dockrl.evaluation.metrics import paired_difference

    d = paired_difference([x == "success" for x in a], [y == "success" for y in c])
    assert tuple(t3["diff_ci"]) == pytest.approx((d.low, d.high))


def test_takeover_requests_start_where_the_policy_went_wrong_with_provenance(tmp_path):
    world = FakeWorld(radius=0.12)
    cfg = RefineConfig(
        iterations=1, demos_per_iteration=3, eval_episodes=40, arms=("takeover",), cells=(2, 2)
    )
    result = Refiner(world.stages(), cfg, tmp_path / "out").run(_base(tmp_path, [[0.5, 0.2]]), "r0")
    ev = result.outcomes(TAKEOVER, 0)
    reqs = result.requests(TAKEOVER, 0)
    assert len(reqs) == 3
    for r in reqs:
        p = r.provenance
        assert p["strategy"] == "takeover" and ev.outcomes[p["episode"]] != "success"
        path = ev.paths[p["episode"]]
        first = path.unlearnt.index(True)
        assert (p["step"], p["reason"]) == (first, "unlearnt")
        assert list(r.pose) == pytest.approx(path.poses[first].tolist()) == p["pose"]
        assert p["perceived_state"] == pytest.approx(path.perceived[first].tolist())
    # each recording's provenance reaches the merge (meta/dockrl.json) by file name
    (prov,) = world.merged
    assert sorted(prov) == ["demo-0.mcap", "demo-1.mcap", "demo-2.mcap"]
    entry = prov["demo-1.mcap"]
    assert entry["arm"] == "takeover" and entry["iteration"] == 1
    assert entry["request"] == "iteration-1-takeover-01"
    assert entry["episode"] == reqs[1].provenance["episode"]
    assert entry["pose"] == reqs[1].provenance["pose"]


def test_takeover_beats_random_when_the_policy_fails_near_the_goal(tmp_path):
    # the base demonstration covers the start region only up to the middle of
    # the walk; take-over demonstrates the missing part where episodes fail
    world = FakeWorld(radius=0.18)
    cfg = RefineConfig(
        iterations=2, demos_per_iteration=4, eval_episodes=60, target_success=1.0, cells=(3, 3)
    )
    base = _base(tmp_path, [[x, 0.1] for x in (0.1, 0.5, 0.9)])
    result = Refiner(world.stages(), cfg, tmp_path / "out").run(base, "r0")
    t, c = result.arm_rows(TAKEOVER), result.arm_rows(RANDOM)
    assert t[-1]["success_rate"] > c[-1]["success_rate"]
    assert t[-1]["diff_ci"][0] > 0


def test_human_operator_gets_a_request_file_then_add_continues(tmp_path):
    world = FakeWorld(radius=0.01)
    cfg = RefineConfig(iterations=1, demos_per_iteration=2, eval_episodes=6, cells=(2, 2))
    out = tmp_path / "out"
    result = Refiner(world.stages(human=True), cfg, out).run(_base(tmp_path, [[0.1, 0.1]]), "r0")
    assert result.status == "awaiting_demos"
    assert result.request_file == out / "requests" / "iteration-1.json"
    req = json.loads(result.request_file.read_text())
    assert "tele-operate" in req["instructions"] and req["pose_names"] == ["x", "y"]
    ids = [r["id"] for r in req["requests"]]
    assert ids == [
        "iteration-1-takeover-00",
        "iteration-1-takeover-01",
        "iteration-1-random-00",
        "iteration-1-random-01",
    ]
    take = req["requests"][0]
    assert take["strategy"] == "takeover" and take["provenance"]["reason"] == "unlearnt"
    assert (out / "requests" / take["picture"]).read_bytes() == b"png"
    assert "picture" not in req["requests"][2]  # random requests have no failed path
    files = []
    for r in req["requests"]:
        f = tmp_path / "rec" / f"{r['id']}.mcap"
        f.parent.mkdir(exist_ok=True)
        f.write_text(json.dumps([r["pose"]["x"], r["pose"]["y"]]))
        files.append(f)
    # running the same command again shows the pending request; other settings are refused
    again = Refiner(world.stages(human=True), cfg, out).run(tmp_path / "base", "r0")
    assert again.status == "awaiting_demos" and again.request_file == result.request_file
    other = RefineConfig(iterations=2, demos_per_iteration=2, eval_episodes=6, cells=(2, 2))
    with pytest.raises(PipelineError, match=r"state.json: a different refine run .* exists here"):
        Refiner(world.stages(human=True), other, out).run(tmp_path / "base", "r0")
    with pytest.raises(PipelineError, match=r"recordings: random: no recordings for this arm"):
        Refiner(world.stages(human=True), load_config(out), out).resume(files[:2])
    stray = tmp_path / "rec" / "my-demo.mcap"
    stray.write_text("[0.1, 0.1]")
    with pytest.raises(PipelineError, match=r"my-demo.mcap: recordings: name it after its request"):
        Refiner(world.stages(human=True), load_config(out), out).resume([*files, stray])
    done = Refiner(world.stages(human=True), load_config(out), out).resume(files)
    assert done.status == "done" and done.stop_reason == "iteration budget 1 used"
    assert [r["demos_added"] for r in done.arm_rows(RANDOM)] == [0, 2]
    assert world.commits[1][3]["inputs"] == [str(f) for f in files[2:]]
    assert world.merged[0]["iteration-1-takeover-01.mcap"]["request"] == ids[1]
    with pytest.raises(PipelineError, match=r"status: no demonstrations were requested"):
        Refiner(world.stages(human=True), cfg, out).resume(files)


def test_bad_config_and_inputs_raise(tmp_path):
    with pytest.raises(PipelineError, match=r"refine: target_success: out of range"):
        RefineConfig(target_success=1.5)
    with pytest.raises(PipelineError, match=r"refine: demos_per_iteration: out of range"):
        RefineConfig(demos_per_iteration=0)
    with pytest.raises(PipelineError, match=r"refine: takeover_back: out of range"):
        RefineConfig(takeover_back=-1)
    with pytest.raises(PipelineError, match=r"refine: arms: dagger: unknown strategy"):
        RefineConfig(arms=("takeover", "dagger"))
    with pytest.raises(PipelineError, match=r"refine: arms: random,random: an arm is listed twice"):
        RefineConfig(arms=("random", "random"))
    with pytest.raises(PipelineError, match=r"refine: arms: need at least one"):
        RefineConfig(arms=())
    with pytest.raises(PipelineError, match=r"state.json: no such refine run file"):
        load_config(tmp_path)
    with pytest.raises(PipelineError, match=r"outcome: need one of"):
        EpisodeOutcomes(np.zeros((1, 2)), ("crashed",), (1,))
    with pytest.raises(PipelineError, match=r"need one per episode, got 2/1/1/1"):
        EpisodeOutcomes(np.zeros((2, 2)), ("success",), (1,))
    world = FakeWorld(radius=0.01)
    cfg = RefineConfig(iterations=1, demos_per_iteration=1, eval_episodes=2)
    out = tmp_path / "o"
    Refiner(world.stages(human=True), cfg, out).run(_base(tmp_path, [[0.1, 0.1]]), "r0")
    with pytest.raises(PipelineError, match=r"nope.mcap: recordings: no such recording"):
        Refiner(world.stages(human=True), cfg, out).resume([tmp_path / "nope.mcap"])
    (out / "state.json").write_text("{broken")
    with pytest.raises(PipelineError, match=r"state.json: line 1: not valid JSON"):
        load_config(out)


def test_takeover_without_trajectories_is_an_error(tmp_path):
    world = FakeWorld(radius=0.01)

    def no_paths(policy, n, seed, poses):
        ev = world.evaluate(policy, n, seed, poses)
        return EpisodeOutcomes(ev.starts, ev.outcomes, ev.steps, ev.poses)

    stages = world.stages()
    stages.evaluate = no_paths
    cfg = RefineConfig(iterations=1, demos_per_iteration=1, eval_episodes=4, arms=("takeover",))
    with pytest.raises(PipelineError, match=r"takeover: the evaluation kept no trajectories"):
        Refiner(stages, cfg, tmp_path / "o").run(_base(tmp_path, [[0.1, 0.1]]), "r0")


def test_arms_keep_equal_demo_counts_when_the_operator_fails_some_poses(tmp_path):
    world = FakeWorld(radius=0.01, fail_above=0.5)
    cfg = RefineConfig(iterations=2, demos_per_iteration=6, eval_episodes=20, cells=(2, 2))
    result = Refiner(world.stages(), cfg, tmp_path / "out").run(_base(tmp_path, [[0.1, 0.1]]), "r0")
    t, c = result.arm_rows(TAKEOVER), result.arm_rows(RANDOM)
    assert [r["demos_added"] for r in t] == [r["demos_added"] for r in c]
    assert t[-1]["demos_added"] < 12  # some poses could not be demonstrated
    recorded = [len(x[3]["inputs"]) for x in world.commits]
    assert recorded[0::2] == recorded[1::2]
    assert result.arm_rows(TAKEOVER)[1]["policy"] == "arms/takeover/iteration-1/policy"
    assert result.path(t[1]["policy"]).is_dir()


def test_an_interrupted_run_continues_where_it_stopped(tmp_path):
    cfg = RefineConfig(iterations=2, demos_per_iteration=2, eval_episodes=10, cells=(2, 2))
    ref = Refiner(FakeWorld(radius=0.2).stages(), cfg, tmp_path / "ref").run(
        _base(tmp_path, [[0.1, 0.1]]), "r0"
    )

    world = FakeWorld(radius=0.2)
    calls = {"n": 0}
    real_ingest = world.ingest

    def flaky_ingest(files, reference, out):
        calls["n"] += 1
        if calls["n"] == 4:  # iteration 2, random arm: after the takeover arm was committed
            raise KeyboardInterrupt
        return real_ingest(files, reference, out)

    stages = world.stages()
    stages.ingest = flaky_ingest
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        Refiner(stages, cfg, out).run(tmp_path / "base", "r0")
    assert len(world.commits) == 3
    done = Refiner(stages, cfg, out).run(tmp_path / "base", "r0")
    assert done.status == "done"
    assert [c[1] for c in world.commits] == ["iteration-1"] * 2 + ["iteration-2"] * 2
    key = ("arm", "iteration", "demos_added", "episodes", "success", "eval_seed")
    assert [[r[k] for k in key] for r in done.rows] == [[r[k] for k in key] for r in ref.rows]
    finished = Refiner(stages, cfg, out).run(tmp_path / "base", "r0")
    assert finished.rows == done.rows and len(world.commits) == 4


def test_a_non_empty_out_dir_that_is_not_a_refine_run_is_refused_unless_overwrite(tmp_path):
    world = FakeWorld(radius=2.0)
    cfg = RefineConfig(iterations=0, demos_per_iteration=1, eval_episodes=4)
    base = _base(tmp_path, [[0.5, 0.5]])
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(OutputExistsError, match=rf"^{out}: already exists and is not a refine run"):
        Refiner(world.stages(), cfg, out).run(base, "r0")
    assert world.trained == [] and (out / "notes.txt").read_text() == "mine"
    assert check_out_dir(tmp_path / "missing") == tmp_path / "missing"
    (tmp_path / "empty").mkdir()
    assert check_out_dir(tmp_path / "empty") == tmp_path / "empty"
    # overwrite replaces the directory by a new run
    result = Refiner(world.stages(), cfg, out).run(base, "r0", overwrite=True)
    assert result.status == "done" and not (out / "notes.txt").exists()
    assert (out / "state.json").is_file() and check_out_dir(out) == out  # a refine run now
    # ... and a refine run too, even one of other settings (without it: refused)
    other = RefineConfig(iterations=0, demos_per_iteration=1, eval_episodes=6)
    with pytest.raises(
        PipelineError, match=r"a different refine run .* new out_dir, or overwrite=True"
    ):
        Refiner(world.stages(), other, out).run(base, "r0")
    again = Refiner(world.stages(), other, out).run(base, "r0", overwrite=True)
    assert again.rows[0]["n_eval"] == 6 and len(world.trained) == 2


def test_a_relative_base_path_outside_out_dir_resolves_in_rows_and_state(tmp_path, monkeypatch):
    _base(tmp_path, [[0.5, 0.5]])
    monkeypatch.chdir(tmp_path)
    cfg = RefineConfig(iterations=0, demos_per_iteration=1, eval_episodes=4)
    result = Refiner(FakeWorld(radius=2.0).stages(), cfg, Path("out")).run(Path("base"), "r0")
    base_row = result.arm_rows(TAKEOVER)[0]
    assert result.path(base_row["dataset"]) == tmp_path / "base"  # not out/base
    state = json.loads((tmp_path / "out" / "state.json").read_text())
    assert state["base"]["dataset"] == str(tmp_path / "base")


def test_add_accepts_bag_directories(tmp_path):
    class BagWorld(FakeWorld):  # a bag directory's start is in its metadata.yaml here
        def ingest(self, files, reference, out):
            texts = [(f / "metadata.yaml" if f.is_dir() else f).read_text() for f in files]
            return self.write(out, np.array([json.loads(t) for t in texts]))

    world = BagWorld(radius=0.01)
    cfg = RefineConfig(iterations=1, demos_per_iteration=1, eval_episodes=4, cells=(2, 2))
    out = tmp_path / "out"
    result = Refiner(world.stages(human=True), cfg, out).run(_base(tmp_path, [[0.1, 0.1]]), "r0")
    files = []
    for r in json.loads(result.request_file.read_text())["requests"]:
        bag = tmp_path / "rec" / r["id"]  # a rosbag2 directory named by the request id
        bag.mkdir(parents=True)
        (bag / "metadata.yaml").write_text(json.dumps([r["start"]["x"], r["start"]["y"]]))
        files.append(bag)
    with pytest.raises(PipelineError, match=r"plain-dir: recordings: no such recording"):
        (tmp_path / "plain-dir").mkdir()
        Refiner(world.stages(human=True), load_config(out), out).resume([tmp_path / "plain-dir"])
    done = Refiner(world.stages(human=True), load_config(out), out).resume(files)
    assert done.status == "done"
    assert next(c[3]["inputs"] for c in world.commits if c[1] == "iteration-1") == [str(files[0])]

"""The refinement loop with fake stages: a 2-D world where an episode succeeds
when a demonstration started within RADIUS of its start."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dockrl.errors import PipelineError
from dockrl.pipeline.refine.failure_regions import Workspace
from dockrl.pipeline.refine.loop import (
    CONTROL,
    TARGETED,
    DatasetSummary,
    EpisodeOutcomes,
    RefineConfig,
    Refiner,
    RefineStages,
    load_config,
)

WS = Workspace(("x", "y"), (0.0, 0.0), (1.0, 1.0))


class FakeWorld:
    def __init__(self, radius: float = 0.25, fail_above: float = 2.0) -> None:
        self.radius = radius
        self.fail_above = fail_above  # the operator cannot demonstrate from x > fail_above
        self.commits: list[tuple[str, str, str | None, dict]] = []
        self.eval_seeds: list[int] = []
        self.trained: list[Path] = []

    @staticmethod
    def starts_of(dataset: Path) -> np.ndarray:
        return np.asarray(json.loads((dataset / "starts.json").read_text()), dtype=float).reshape(
            -1, 2
        )

    @staticmethod
    def write(dataset: Path, starts: np.ndarray) -> Path:
        dataset.mkdir(parents=True, exist_ok=True)
        (dataset / "starts.json").write_text(json.dumps(np.asarray(starts).tolist()))
        return dataset

    def train(self, dataset: Path, out: Path, seed: int) -> Path:
        self.trained.append(dataset)
        return self.write(out, self.starts_of(dataset))

    def evaluate(self, policy: Path, n: int, seed: int) -> EpisodeOutcomes:
        self.eval_seeds.append(seed)
        demos = self.starts_of(policy)
        starts = WS.sample_uniform(n, np.random.default_rng(seed))
        outcomes = []
        for s in starts:
            near = len(demos) and np.min(np.linalg.norm(demos - s, axis=1)) < self.radius
            outcomes.append("success" if near else ("false_positive" if s[0] > 0.5 else "aborted"))
        return EpisodeOutcomes(starts, tuple(outcomes), tuple(10 for _ in outcomes))

    def collect(self, starts: np.ndarray, out: Path, seed: int) -> list[Path]:
        out.mkdir(parents=True, exist_ok=True)
        files = []
        for i, s in enumerate(starts):
            if s[0] > self.fail_above:
                continue
            f = out / f"demo-{i}.mcap"
            f.write_text(json.dumps(list(s)))
            files.append(f)
        return files

    def ingest(self, files, reference: Path, out: Path) -> Path:
        return self.write(out, np.array([json.loads(Path(f).read_text()) for f in files]))

    def discretize(self, dataset: Path, reference: Path, out: Path) -> Path:
        return self.write(out, self.starts_of(dataset))

    def merge(self, base: Path, add: Path, out: Path) -> Path:
        return self.write(out, np.concatenate([self.starts_of(base), self.starts_of(add)]))

    def summarize(self, dataset: Path) -> DatasetSummary:
        s = self.starts_of(dataset)
        cells = {tuple(c) for c in np.floor(s * 5).astype(int).tolist()}
        return DatasetSummary(len(s), 10 * len(s), len(cells) / 25)

    def commit(self, dataset: Path, arm: str, tag: str, parent, lineage) -> str:
        suffix = "" if arm == TARGETED else f"-{arm}"
        self.commits.append((suffix, tag, parent, lineage))
        return f"rev{len(self.commits)}{suffix}"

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
        )


def _base(tmp_path: Path, starts) -> Path:
    return FakeWorld.write(tmp_path / "base", np.asarray(starts, dtype=float))


def test_stops_at_target_success(tmp_path):
    world = FakeWorld(radius=2.0)  # every start is near a demo
    cfg = RefineConfig(iterations=5, demos_per_iteration=3, eval_episodes=10, target_success=0.9)
    result = Refiner(world.stages(), cfg, tmp_path / "out").run(_base(tmp_path, [[0.5, 0.5]]), "r0")
    assert result.status == "done"
    assert result.stop_reason.startswith("target success 0.9 reached")
    assert [r["iteration"] for r in result.rows] == [0, 0]
    assert world.commits == []
    assert len(world.trained) == 1  # both arms share the base revision: trained once


def test_stops_at_iteration_budget(tmp_path):
    world = FakeWorld(radius=0.01)  # target never reached
    cfg = RefineConfig(iterations=2, demos_per_iteration=2, eval_episodes=8, cells=(3, 3))
    result = Refiner(world.stages(), cfg, tmp_path / "out").run(_base(tmp_path, [[0.1, 0.1]]), "r0")
    assert result.stop_reason == "iteration budget 2 used"
    assert [r["iteration"] for r in result.arm_rows(TARGETED)] == [0, 1, 2]
    assert [r["demos_added"] for r in result.arm_rows(TARGETED)] == [0, 2, 4]
    tags = [(suffix, tag) for suffix, tag, _, _ in world.commits]
    assert tags == [
        ("", "iteration-1"),
        ("-control", "iteration-1"),
        ("", "iteration-2"),
        ("-control", "iteration-2"),
    ]
    # lineage: parent chain, stage, params, inputs
    _, _, parent, lineage = world.commits[2]
    assert parent == "rev1" and lineage["parent"] == "rev1"
    assert lineage["stage"] == "refine" and lineage["params"]["iteration"] == 2
    assert len(lineage["inputs"]) == 2
    assert result.arm_rows(TARGETED)[2]["revision"] == "rev3"


def test_stops_at_demo_budget_with_a_partial_last_batch(tmp_path):
    world = FakeWorld(radius=0.01)
    cfg = RefineConfig(iterations=10, demos_per_iteration=2, eval_episodes=5, max_demos=3)
    result = Refiner(world.stages(), cfg, tmp_path / "out").run(_base(tmp_path, [[0.1, 0.1]]), "r0")
    assert result.stop_reason == "demonstration budget 3 used"
    assert [r["demos_added"] for r in result.arm_rows(TARGETED)] == [0, 2, 3]
    assert result.arm_rows(TARGETED)[-1]["episodes"] == 4


def test_control_arm_gets_the_same_number_of_demos_and_eval_seeds(tmp_path):
    world = FakeWorld(radius=0.15)
    cfg = RefineConfig(iterations=3, demos_per_iteration=4, eval_episodes=30, target_success=1.0)
    result = Refiner(world.stages(), cfg, tmp_path / "out").run(_base(tmp_path, [[0.1, 0.1]]), "r0")
    t, c = result.arm_rows(TARGETED), result.arm_rows(CONTROL)
    assert [r["demos_added"] for r in t] == [r["demos_added"] for r in c] == [0, 4, 8, 12]
    assert [r["eval_seed"] for r in t] == [r["eval_seed"] for r in c]
    assert len({r["eval_seed"] for r in t}) == 4  # fresh starts every iteration
    # identical starting revision and evaluation for both arms
    assert t[0]["success"] == c[0]["success"] and t[0]["revision"] == c[0]["revision"] == "r0"
    # targeted starts come from failures of the targeted arm's evaluation
    req = result.requested(TARGETED, 0)
    ev = result.outcomes(TARGETED, 0)
    failed = ev.failed_starts()
    assert req is not None and req.shape == (4, 2)
    nearest = np.min(np.linalg.norm(failed[None, :, :] - req[:, None, :], axis=2), axis=1)
    assert (nearest < 0.5).all()


def test_targeting_beats_control_when_failures_cluster(tmp_path):
    world = FakeWorld(radius=0.2)
    cfg = RefineConfig(
        iterations=2, demos_per_iteration=6, eval_episodes=60, target_success=1.0, cells=(4, 4)
    )
    base = _base(tmp_path, [[x, y] for x in (0.1, 0.3) for y in np.linspace(0.05, 0.95, 6)])
    result = Refiner(world.stages(), cfg, tmp_path / "out").run(base, "r0")
    t, c = result.arm_rows(TARGETED), result.arm_rows(CONTROL)
    assert t[-1]["success_rate"] >= c[-1]["success_rate"]
    lo, hi = t[-1]["success_ci"]
    assert lo <= t[-1]["success_rate"] <= hi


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
        "iteration-1-targeted-00",
        "iteration-1-targeted-01",
        "iteration-1-control-00",
        "iteration-1-control-01",
    ]
    files = []
    for r in req["requests"]:
        f = tmp_path / "rec" / f"{r['id']}.mcap"
        f.parent.mkdir(exist_ok=True)
        f.write_text(json.dumps([r["start"]["x"], r["start"]["y"]]))
        files.append(f)
    # running the same command again shows the pending request; other settings are refused
    again = Refiner(world.stages(human=True), cfg, out).run(tmp_path / "base", "r0")
    assert again.status == "awaiting_demos" and again.request_file == result.request_file
    other = RefineConfig(iterations=2, demos_per_iteration=2, eval_episodes=6, cells=(2, 2))
    with pytest.raises(PipelineError, match=r"state.json: a different refine run .* exists here"):
        Refiner(world.stages(human=True), other, out).run(tmp_path / "base", "r0")
    # missing control recordings are refused
    with pytest.raises(PipelineError, match=r"--add: control: no recordings for this arm"):
        Refiner(world.stages(human=True), load_config(out), out).resume(files[:2])
    done = Refiner(world.stages(human=True), load_config(out), out).resume(files)
    assert done.status == "done" and done.stop_reason == "iteration budget 1 used"
    assert [r["demos_added"] for r in done.arm_rows(CONTROL)] == [0, 2]
    assert world.commits[1][3]["inputs"] == [str(f) for f in files[2:]]
    with pytest.raises(PipelineError, match=r"status: no demonstrations were requested"):
        Refiner(world.stages(human=True), cfg, out).resume(files)


def test_bad_config_and_inputs_raise(tmp_path):
    with pytest.raises(PipelineError, match=r"refine: target_success: out of range"):
        RefineConfig(target_success=1.5)
    with pytest.raises(PipelineError, match=r"refine: demos_per_iteration: out of range"):
        RefineConfig(demos_per_iteration=0)
    with pytest.raises(PipelineError, match=r"state.json: missing"):
        load_config(tmp_path)
    with pytest.raises(PipelineError, match=r"outcome: need one of"):
        EpisodeOutcomes(np.zeros((1, 2)), ("crashed",), (1,))
    with pytest.raises(PipelineError, match=r"need one per episode, got 2/1/1"):
        EpisodeOutcomes(np.zeros((2, 2)), ("success",), (1,))
    world = FakeWorld(radius=0.01)
    cfg = RefineConfig(iterations=1, demos_per_iteration=1, eval_episodes=2)
    out = tmp_path / "o"
    Refiner(world.stages(human=True), cfg, out).run(_base(tmp_path, [[0.1, 0.1]]), "r0")
    with pytest.raises(PipelineError, match=r"nope.mcap: --add: no such recording"):
        Refiner(world.stages(human=True), cfg, out).resume([tmp_path / "nope.mcap"])
    (out / "state.json").write_text("{broken")
    with pytest.raises(PipelineError, match=r"state.json: line 1: invalid JSON"):
        load_config(out)


def test_arms_keep_equal_demo_counts_when_the_operator_fails_some_starts(tmp_path):
    world = FakeWorld(radius=0.01, fail_above=0.5)
    cfg = RefineConfig(iterations=2, demos_per_iteration=6, eval_episodes=20, cells=(2, 2))
    result = Refiner(world.stages(), cfg, tmp_path / "out").run(_base(tmp_path, [[0.1, 0.1]]), "r0")
    t, c = result.arm_rows(TARGETED), result.arm_rows(CONTROL)
    assert [r["demos_added"] for r in t] == [r["demos_added"] for r in c]
    assert t[-1]["demos_added"] < 12  # some starts could not be demonstrated
    recorded = [len(x[3]["inputs"]) for x in world.commits]
    assert recorded[0::2] == recorded[1::2]
    assert result.arm_rows(TARGETED)[1]["policy"] == "arms/targeted/iteration-1/policy"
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
        if calls["n"] == 4:  # iteration 2, control arm: after the targeted arm was committed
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


def test_a_relative_base_path_outside_out_dir_resolves_in_rows_and_state(tmp_path, monkeypatch):
    _base(tmp_path, [[0.5, 0.5]])
    monkeypatch.chdir(tmp_path)
    cfg = RefineConfig(iterations=0, demos_per_iteration=1, eval_episodes=4)
    result = Refiner(FakeWorld(radius=2.0).stages(), cfg, Path("out")).run(Path("base"), "r0")
    base_row = result.arm_rows(TARGETED)[0]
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
    with pytest.raises(PipelineError, match=r"plain-dir: --add: no such recording"):
        (tmp_path / "plain-dir").mkdir()
        Refiner(world.stages(human=True), load_config(out), out).resume([tmp_path / "plain-dir"])
    done = Refiner(world.stages(human=True), load_config(out), out).resume(files)
    assert done.status == "done"
    assert next(c[3]["inputs"] for c in world.commits if c[1] == "iteration-1") == [str(files[0])]

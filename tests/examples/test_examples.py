"""Each example folder end to end at a small size, only through its files:
operator demos (teleop-sim) -> ingest -> discretize -> train single and Gaussian ->
evaluate (the task read back from the policy, as ``dockrl evaluate POLICY`` does)."""

from __future__ import annotations

from pathlib import Path

import pytest

from dockrl.pipeline.stages.discretize import discretize_dataset
from dockrl.pipeline.stages.evaluate import EvaluateOptions, evaluate
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations
from dockrl.pipeline.stages.train import TrainConfig, train_policy

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

#: example -> (demonstrations, operator noise, gamma, Gaussian sigma, evaluation episodes)
SIZES = {
    "mountaincar": (6, 0.0, 0.95, 0.85, 10),
    "cartpole": (5, 0.1, 0.99, 0.85, 6),
    "frozenlake": (4, 0.1, 0.65, 0.5, 10),
}


def run_example(name: str, tmp_path: Path) -> dict[str, dict]:
    """The example's pipeline; returns evaluate's summary per activation."""
    folder = EXAMPLES / name
    demos, noise, gamma, sigma, episodes = SIZES[name]
    options = TeleopOptions(n_episodes=demos, seed=0, suboptimal_prob=noise, until_kept=True)
    report = record_demonstrations(folder / "task.toml", tmp_path / "rec", options)
    assert report.kept == demos
    ingest(
        [tmp_path / "rec"],
        tmp_path / "rec" / "topic_map.toml",
        tmp_path / "ds",
        IngestOptions(workers=0),
    )
    discretize_dataset(tmp_path / "ds", tmp_path / "dsd", folder / "spec.toml", coverage=False)
    out = {}
    for activation in ("single", "gaussian"):
        cfg = TrainConfig(activation=activation, gamma=gamma, sigma=sigma, trials=300)
        train_policy(tmp_path / "dsd", tmp_path / activation, cfg)
        res = evaluate(
            tmp_path / activation, None, EvaluateOptions(episodes=episodes, seed=1)
        )  # the recorded task
        assert res.summary["task"] == name and res.warnings == []
        out[activation] = res.summary
        out[activation]["mean_steps"] = sum(e.steps for e in res.result.episodes) / episodes
    return out


def test_mountaincar(tmp_path: Path) -> None:
    s = run_example("mountaincar", tmp_path)
    assert s["gaussian"]["success"] >= 8 and s["single"]["success"] >= 8
    assert s["gaussian"]["abort_reasons"] in ({}, {"time_limit": 10 - s["gaussian"]["success"]})


def test_frozenlake(tmp_path: Path) -> None:
    s = run_example("frozenlake", tmp_path)
    assert s["gaussian"]["success"] == 10 and s["single"]["success"] == 10
    assert s["gaussian"]["mean_steps_success"] == pytest.approx(6.0)  # a shortest path


def test_cartpole(tmp_path: Path) -> None:
    from dockrl.evaluation.rollouts import evaluate_policy
    from dockrl.evaluation.tasks.registry import resolve_task

    s = run_example("cartpole", tmp_path)
    task = resolve_task(EXAMPLES / "cartpole" / "task.toml")

    class Untrained:  # every action tied: a random policy
        action_names = ("PUSH_LEFT", "PUSH_RIGHT")

        def act(self, state, *, greedy=True, rng=None):
            return int(rng.integers(2))

    base = evaluate_policy(Untrained(), task.entry_point, 6, seed=1, record_trajectories=False)
    random_steps = sum(e.steps for e in base.episodes) / 6
    steps = s["gaussian"]["mean_steps"]
    print(f"cartpole: trained {steps:.1f} steps vs random {random_steps:.1f}")
    assert s["gaussian"]["episodes"] == 6 and steps > 2 * random_steps


def test_sweep_task_cell_runs_an_example() -> None:
    from dockrl.errors import ConfigError
    from dockrl.experiments.sweep_cells import Cell, run_cell

    folder = EXAMPLES / "frozenlake"
    params = {"task": str(folder / "task.toml"), "spec": str(folder / "spec.toml")}
    cell = {**params, "demos": 3, "episodes": 10, "sigma": 0.5, "operator_noise": 0.1}
    out = run_cell(Cell("task", cell, seed=2))
    assert out["success"] == 1.0 and out["episodes"] == 10 and out["mean_steps_success"] == 6.0
    with pytest.raises(ConfigError, match=r"sweep: task: spec: required"):
        run_cell(Cell("task", {"task": params["task"]}, seed=0))


def test_a_dockrl_run_pipeline_on_a_task_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """teleop-sim and evaluate stages take a task file as env (relative to the cwd)."""
    import json

    from click.testing import CliRunner

    from dockrl.cli import app

    folder = EXAMPLES / "frozenlake"
    (tmp_path / "task.toml").write_text((folder / "task.toml").read_text())
    (tmp_path / "operator.py").write_text((folder / "operator.py").read_text())
    pipe = tmp_path / "pipeline.toml"
    pipe.write_text(
        f"""[pipeline]
name = "frozenlake"
workdir = "run"
seed = 3

[[stage]]
name = "recordings"
kind = "teleop-sim"
env = "task.toml"
episodes = 3

[[stage]]
name = "raw"
kind = "ingest"

[[stage]]
name = "data"
kind = "discretize"
spec = "{folder / "spec.toml"}"

[[stage]]
name = "policy"
kind = "train"
activation = "single"

[[stage]]
name = "eval"
kind = "evaluate"
env = "task.toml"
episodes = 5
"""
    )
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(app, ["run", str(pipe)], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    summary = json.loads((tmp_path / "run" / "eval" / "evaluation.json").read_text())
    assert summary["task"] == "frozenlake" and summary["success"] == 5
    side = json.loads((tmp_path / "run" / "data" / "meta" / "dockrl.json").read_text())
    assert side["task"]["name"] == "frozenlake"  # recorded at ingest, carried by discretize

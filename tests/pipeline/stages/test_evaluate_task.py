"""The evaluate stage on a task file (MountainCar-v0 from examples/mountaincar)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dockrl.cli import main
from dockrl.errors import PipelineError
from dockrl.evaluation.rollouts import load_trajectories
from dockrl.pipeline.stages.evaluate import EvaluateOptions, evaluate

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "mountaincar"


def run_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``dockrl ARGV`` as the console script runs it: (exit code, stdout, stderr)."""
    try:
        main(argv)
        code = 0
    except SystemExit as err:
        code = int(err.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def weighted_policy(out: Path, prefer: dict[str, float], task: dict | None = None) -> Path:
    """A saved policy over examples/mountaincar/spec.toml with constant action weights."""
    from dockrl.datasets.spec.discretizer import load_spec
    from dockrl.training.activation import SingleActivation
    from dockrl.training.policy import Policy
    from dockrl.training.sarsa import SupervisedSarsa

    bundle = load_spec(EXAMPLE / "spec.toml")
    shape = bundle.discretizer.shape
    names = list(bundle.actions.names)
    n = int(np.prod(shape))
    weights = np.zeros((len(names), n))
    for name, w in prefer.items():
        weights[names.index(name)] = w
    model = SupervisedSarsa(n, len(names), SingleActivation(shape), weights=weights)
    source = {"task": task} if task is not None else {}
    return Policy(model, bundle.spec.to_dict(), names, source=source).save(out)


def test_evaluate_a_task_file_with_plots(tmp_path: Path) -> None:
    pol = weighted_policy(tmp_path / "pol", {"RIGHT": 1.0})
    out = evaluate(
        pol,
        EXAMPLE / "task.toml",
        EvaluateOptions(episodes=3, seed=1, out_dir=tmp_path / "ev", plot_episodes=[0]),
    )
    s = out.summary
    assert s["task"] == "mountaincar" and s["env"] == "dockrl-task/mountaincar"
    assert s["aborted"] == 3 and s["abort_reasons"] == {"time_limit": 3}  # RIGHT alone fails
    recs = load_trajectories(tmp_path / "ev" / "trajectories.jsonl")
    assert [len(r.actions) for r in recs] == [200, 200, 200]
    assert set(recs[0].actions) == {"RIGHT"} and len(recs[0].perceived[0]) == 2
    assert (tmp_path / "ev" / "fig8_episode_0.png").stat().st_size > 1000


def test_workers_give_the_same_result(tmp_path: Path) -> None:
    pol = weighted_policy(tmp_path / "pol", {})  # nothing learnt: random ties everywhere
    one = evaluate(
        pol, EXAMPLE / "task.toml", EvaluateOptions(episodes=4, seed=2, workers=1)
    ).summary
    two = evaluate(
        pol, EXAMPLE / "task.toml", EvaluateOptions(episodes=4, seed=2, workers=2)
    ).summary
    assert one == two


def test_recorded_task_is_the_default_and_a_mismatch_warns(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from dockrl.evaluation.tasks.registry import resolve_task, task_record_of

    record = task_record_of(resolve_task(EXAMPLE / "task.toml"))
    pol = weighted_policy(tmp_path / "pol", {"RIGHT": 1.0}, task=record)
    out = evaluate(pol, None, EvaluateOptions(episodes=1, seed=0))
    assert out.summary["task"] == "mountaincar" and out.warnings == []
    other = tmp_path / "task.toml"
    other.write_text(
        (EXAMPLE / "task.toml")
        .read_text()
        .replace("max_episode_steps = 200", "max_episode_steps = 50")
    )
    out = evaluate(pol, other, EvaluateOptions(episodes=1, seed=0))
    assert out.result.episodes[0].steps == 50
    assert len(out.warnings) == 1 and "max_episode_steps" in out.warnings[0]
    assert "'mountaincar'" in out.warnings[0] and str(pol) in out.warnings[0]
    code, out_text, err = run_cli(
        ["evaluate", str(pol), "--task", str(other), "--episodes", "1"], capsys
    )
    assert code == 0 and "warning: task 'mountaincar'" in err and "aborted" in out_text


def test_policy_and_task_must_agree(tmp_path: Path) -> None:
    pol = weighted_policy(tmp_path / "pol", {"RIGHT": 1.0})
    with pytest.raises(PipelineError, match=r"state: components .* are not the variables"):
        evaluate(
            pol,
            _renamed(tmp_path, 'velocity = "observation[1]"', 'speed = "observation[1]"'),
            EvaluateOptions(episodes=1),
        )
    with pytest.raises(PipelineError, match=r"actions: the policy .* has labels \['NONE'\]"):
        evaluate(pol, _renamed(tmp_path, "NONE = 1\n", ""), EvaluateOptions(episodes=1))
    with pytest.raises(PipelineError, match=r"task: the policy records no task"):
        evaluate(pol, None, EvaluateOptions(episodes=1))


def _renamed(tmp_path: Path, old: str, new: str) -> Path:
    path = tmp_path / f"task{len(list(tmp_path.glob('task*.toml')))}.toml"
    path.write_text((EXAMPLE / "task.toml").read_text().replace(old, new))
    return path


def test_cli_task_and_env_are_exclusive(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pol = weighted_policy(tmp_path / "pol", {"RIGHT": 1.0})
    argv = ["evaluate", str(pol), "--env", "gridworld", "--task", "x.toml", "--episodes", "1"]
    code, _, err = run_cli(argv, capsys)
    assert code == 1 and err == "dockrl: error: --task: give --env ID or --task FILE, not both\n"
    ev = tmp_path / "ev"
    argv = ["evaluate", str(pol), "--task", str(tmp_path / "no.toml"), "--episodes", "1"]
    code, _, err = run_cli([*argv, "--out", str(ev)], capsys)
    assert code == 1 and err.count("\n") == 1 and "no.toml: no such task file" in err
    assert not ev.exists()
    summary = tmp_path / "s.json"
    code, _, _ = run_cli(
        [
            "evaluate",
            str(pol),
            "--task",
            str(EXAMPLE / "task.toml"),
            "--episodes",
            "2",
            "--json",
            str(summary),
        ],
        capsys,
    )
    assert code == 0 and json.loads(summary.read_text())["episodes"] == 2

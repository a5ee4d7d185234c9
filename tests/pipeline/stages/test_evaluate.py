"""Tests of the evaluate stage: summary JSON, trajectories, Fig. 8 PNGs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from dockrl.errors import OutputExistsError, PipelineError
from dockrl.evaluation.rollouts import load_trajectories
from dockrl.pipeline.stages.evaluate import EvaluateOptions, evaluate


def constant_policy(preset: str, action: str, out: Path) -> Path:
    """A saved policy that always prefers ``action`` (its weight is 1 in every state)."""
    from dockrl.datasets.spec.discretizer import load_preset
    from dockrl.training.activation import SingleActivation
    from dockrl.training.policy import Policy
    from dockrl.training.sarsa import SupervisedSarsa

    bundle = load_preset(preset)
    shape = bundle.discretizer.shape
    names = list(bundle.actions.names)
    n = int(np.prod(shape))
    weights = np.zeros((len(names), n))
    weights[names.index(action)] = 1.0
    model = SupervisedSarsa(n, len(names), SingleActivation(shape), weights=weights)
    return Policy(model, bundle.spec.to_dict(), names).save(out)


def test_forward_always_F_outputs(tmp_path: Path) -> None:
    pol = constant_policy("dock-forward", "F", tmp_path / "pol")
    out = evaluate(
        pol,
        "dock-forward",
        EvaluateOptions(
            episodes=4,
            seed=3,
            out_dir=tmp_path / "ev",
            json_path=tmp_path / "s.json",
            plot_episodes=[0, 2],
        ),
    )
    s = json.loads((tmp_path / "s.json").read_text())
    assert s == json.loads((tmp_path / "ev" / "summary.json").read_text())
    assert s["episodes"] == 4 and s["success"] + s["false_positive"] + s["aborted"] == 4
    assert s["env"] == "dockrl/DockForward-v0" and s["perception"] == "analytic"
    for key in ("mean_steps_success", "std_steps_success", "success_ci", "aborted_ci"):
        assert key in s
    recs = load_trajectories(tmp_path / "ev" / "trajectories.jsonl")
    assert len(recs) == 4
    assert all(set(r.actions) == {"F"} for r in recs)
    seen = [r for r in recs if r.perceived[0][0] is not None]  # markers detected at the start
    assert len(seen) >= 3  # one start of seed 3 has them lost (a drop-out): its pose is None
    for r in recs:  # perceived poses reconstructed, one per state, near the true ones at start
        assert len(r.perceived_poses) == len(r.perceived) == r.steps + 1
        if r not in seen:
            assert r.perceived_poses[0] == [None, None, None]
            continue
        # the perceived heading comes from phi over the 7 cm marker spacing, and at 40 cm
        # the markers' heights snap to whole pixels (2 cm of d each), so a frame's phi can be
        # off by several cm and the heading with it; the range comes from d alone
        px, py = r.perceived_poses[0][:2]
        assert abs(math.hypot(px, py) - math.hypot(*r.true_poses[0][:2])) < 0.05
    assert [r.outcome for r in recs] == [e.outcome for e in out.result.episodes]
    # walking straight at the panel never docks from the side; it collides or loses the markers
    assert s["aborted"] == sum(r.outcome == "aborted" for r in recs)
    assert sorted(p.name for p in out.plots) == ["fig8_episode_0.png", "fig8_episode_2.png"]
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in out.plots)


def test_gridworld_always_up(tmp_path: Path) -> None:
    pol = constant_policy("gridworld-25", "UP", tmp_path / "pol")
    out = evaluate(
        pol,
        "gridworld",
        EvaluateOptions(
            episodes=6, seed=0, out_dir=tmp_path / "ev", plot_episodes=[1], max_steps=60
        ),
    )
    for rec in out.result.episodes:
        x0, y0 = rec.start
        # UP only: success iff starting in the goal column (goal (12, 24)); walls keep it in place
        assert (rec.outcome == "success") == (x0 == 12)
        if rec.outcome == "success":
            assert rec.steps == 24 - y0
    recs = load_trajectories(tmp_path / "ev" / "trajectories.jsonl")
    assert all(r.perceived_poses == r.true_poses for r in recs)
    assert out.summary["perception"] is None
    assert out.plots[0].exists()


def test_workers_do_not_change_results(tmp_path: Path) -> None:
    pol = constant_policy("dock-backward", "L", tmp_path / "pol")
    a = evaluate(pol, "dock-backward", EvaluateOptions(episodes=3, seed=5))
    b = evaluate(pol, "dock-backward", EvaluateOptions(episodes=3, seed=5, workers=2))
    assert [(e.outcome, e.steps) for e in a.result.episodes] == [
        (e.outcome, e.steps) for e in b.result.episodes
    ]


def test_bad_arguments(tmp_path: Path) -> None:
    pol = constant_policy("dock-forward", "F", tmp_path / "pol")
    known = r"\(known: dock-backward, dock-forward, gridworld\)"
    with pytest.raises(PipelineError, match=rf"^env: unknown task 'moon' {known}"):
        evaluate(pol, "moon", EvaluateOptions(episodes=1))
    # library errors name the parameters (the CLI's flags are in commands/parsing.py)
    with pytest.raises(PipelineError, match=r"^plot_episodes: \[5\] outside the 2"):
        evaluate(
            pol, "dock-forward", EvaluateOptions(episodes=2, plot_episodes=[5], out_dir=tmp_path)
        )
    with pytest.raises(PipelineError, match=r"^plot_episodes: needs out_dir"):
        evaluate(pol, "dock-forward", EvaluateOptions(episodes=2, plot_episodes=[0]))
    with pytest.raises(PipelineError, match=r"^perception: gridworld has no camera"):
        evaluate(pol, "gridworld", EvaluateOptions(episodes=1, perception="rendered"))
    with pytest.raises(PipelineError, match=r"^perception: unknown mode 'sonar'"):
        evaluate(pol, "dock-forward", EvaluateOptions(episodes=1, perception="sonar"))
    from dockrl.errors import PolicyError

    with pytest.raises(PolicyError, match=r"config.json: no such policy config"):
        evaluate(tmp_path / "nope", "dock-forward", EvaluateOptions(episodes=1))


def test_options_are_checked_when_built() -> None:
    # before the policy is loaded: one line naming the field
    cases = [
        ({"episodes": -1}, r"^episodes: expected an integer >= 0, got -1"),
        ({"episodes": 2, "workers": 0}, r"^workers: expected an integer >= 1, got 0"),
        ({"episodes": 2, "max_steps": 0}, r"^max_steps: expected an integer >= 1, got 0"),
        ({"episodes": 2, "selection": "best"}, r"^selection: expected one of \['greedy-random'"),
        ({"episodes": 2, "executor": "dask"}, r"^executor: unknown executor 'dask'"),
        ({"episodes": 2, "perception": "sonar"}, r"^perception: unknown mode 'sonar'"),
        ({"episodes": 2, "plot_episodes": [-1], "out_dir": "x"}, r"^plot_episodes: \[-1\]"),
    ]
    for kwargs, match in cases:
        with pytest.raises(PipelineError, match=match):
            EvaluateOptions(**kwargs)
    assert EvaluateOptions(episodes=2, greedy=True).selection == "greedy"
    assert EvaluateOptions(episodes=2, greedy=False, selection="softmax").selection == "softmax"


@pytest.mark.slow
def test_ray_executor_gives_the_local_results(tmp_path: Path, ray_session: object) -> None:
    pol = constant_policy("dock-forward", "F", tmp_path / "pol")
    local = evaluate(pol, "dock-forward", EvaluateOptions(episodes=6, seed=11, workers=1))
    ray = evaluate(
        pol, "dock-forward", EvaluateOptions(episodes=6, seed=11, workers=2, executor="ray")
    )
    key = [(e.start, e.outcome, e.steps) for e in local.result.episodes]
    assert key == [(e.start, e.outcome, e.steps) for e in ray.result.episodes]
    assert ray.summary["episodes"] == 6


def test_existing_outputs_refused_unless_overwrite(tmp_path: Path) -> None:
    pol = constant_policy("gridworld-25", "UP", tmp_path / "pol")
    (tmp_path / "ev").mkdir()
    (tmp_path / "ev" / "old.txt").write_text("old")
    (tmp_path / "s.json").write_text("{}")
    with pytest.raises(OutputExistsError, match=r"ev: already exists \(pass overwrite=True"):
        evaluate(
            pol, "gridworld", EvaluateOptions(episodes=2, out_dir=tmp_path / "ev", max_steps=5)
        )
    with pytest.raises(OutputExistsError, match=r"s.json: already exists"):
        evaluate(
            pol,
            "gridworld",
            EvaluateOptions(episodes=2, json_path=tmp_path / "s.json", max_steps=5),
        )
    assert (tmp_path / "s.json").read_text() == "{}"
    assert sorted(p.name for p in (tmp_path / "ev").iterdir()) == ["old.txt"]
    options = EvaluateOptions(
        episodes=2, out_dir=tmp_path / "ev", json_path=tmp_path / "s.json", max_steps=5,
        overwrite=True,
    )  # fmt: skip
    evaluate(pol, "gridworld", options)
    assert json.loads((tmp_path / "s.json").read_text())["episodes"] == 2
    assert json.loads((tmp_path / "ev" / "summary.json").read_text())["episodes"] == 2

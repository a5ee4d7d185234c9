"""Refine experiments over seeds: one seed end to end, and the seed summary."""

from __future__ import annotations

import pytest

from dockrl.errors import ConfigError, PipelineError
from dockrl.experiments.refine_runs import RefineExperiment, run_refine_seed, summarize_seeds


def _seed(seed: int, t_success: list[float], r_success: list[float], t_out, r_out, reach):
    def arm(success, outcomes, to_target):
        return {
            "demos_added": [0, 5, 10][: len(success)],
            "success": success,
            "false_positive": [o.count("false_positive") / len(o) for o in [outcomes]]
            * len(success),
            "demos_to_target": to_target,
            "final_outcomes": outcomes,
        }

    return {
        "seed": seed,
        "arms": {
            "takeover": arm(t_success, t_out, reach[0]),
            "random": arm(r_success, r_out, reach[1]),
        },
    }


def test_summary_over_seeds_pairs_the_arms_on_the_same_starts():
    exp = RefineExperiment(iterations=2, demos_per_iteration=5)
    s, f, a = "success", "false_positive", "aborted"
    per_seed = [
        _seed(0, [0.5, 0.75], [0.5, 0.5], [s, s, s, a], [s, s, f, a], (5, None)),
        _seed(1, [0.5, 1.0], [0.5, 0.75], [s, s, s, s], [s, s, s, f], (5, 10)),
    ]
    out = summarize_seeds(exp, per_seed)
    assert out["final_success"]["takeover"]["per_seed"] == [0.75, 1.0]
    assert out["final_success"]["takeover"]["mean"] == pytest.approx(0.875)
    d = out["demos_to_target"]
    assert d["takeover"] == {
        "mean": 5.0,
        "reached": "2/2",
        "per_seed": [5, 5],
        "mean_censored": 5.0,
    }
    # a seed that never reached the target counts as one batch past the budget (10 + 5)
    assert d["random"]["reached"] == "1/2" and d["random"]["mean_censored"] == pytest.approx(12.5)
    p = out["paired_difference"]["takeover"]
    assert p["vs"] == "random" and p["per_seed"] == pytest.approx([0.25, 0.25])
    assert p["ci95"] == pytest.approx([0.25, 0.25])  # no spread over seeds
    lo, hi = p["pooled_newcombe_ci95"]
    assert lo < 0.25 < hi
    fp = out["paired_difference_false_positive"]["takeover"]
    assert fp["per_seed"] == pytest.approx([-0.25, -0.25])
    assert "random" not in out["paired_difference"]


@pytest.mark.slow
def test_one_seed_runs_every_arm_on_the_same_held_out_starts(tmp_path):
    exp = RefineExperiment(
        base_demos=2, iterations=1, demos_per_iteration=2, eval_episodes=8, trials=20
    )
    run = run_refine_seed(exp, 3, tmp_path)
    assert run["seed"] == 3 and run["base_demos_kept"] == 2
    t, r = run["arms"]["takeover"], run["arms"]["random"]
    assert t["demos_added"] == r["demos_added"] and t["demos_added"][0] == 0
    assert t["success"][0] == r["success"][0]  # the same base policy on the same starts
    assert len(t["final_outcomes"]) == len(r["final_outcomes"]) == 8
    assert set(t["takeover_reasons"]) <= {"unlearnt", "before-failure"}
    assert (tmp_path / "refine" / "report.html").is_file()


def test_bad_experiments_raise():
    with pytest.raises(PipelineError, match=r"experiment: arms: x: unknown strategy"):
        RefineExperiment(arms=("x",))
    with pytest.raises(ConfigError, match=r"experiment: eval_episodes: must be >= 1"):
        RefineExperiment(eval_episodes=0)

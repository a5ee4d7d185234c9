"""Table 1 experiment on small settings: dataset round trip, rows, plausibility."""

from __future__ import annotations

import numpy as np
import pytest

from dockrl.errors import EvaluationError
from dockrl.experiments.table1 import (
    Table1Config,
    format_table1,
    paper_routes,
    reproduce_table1,
    route_actions,
)


def test_paper_routes_cover_borders_and_centre() -> None:
    routes = paper_routes()
    lengths = [len(route_actions(r)[1]) for r in routes]
    assert lengths == [24, 36, 36]  # the paper counts positions: 25 + 37 + 37 = 99
    cells = np.unique(np.concatenate([route_actions(r)[0] for r in routes]), axis=0)
    assert len(cells) / 625 == pytest.approx(0.1536, abs=1e-4)


def test_reproduce_small() -> None:
    cfg = Table1Config(seeds=2, trials=60, n_test=40)
    result = reproduce_table1(cfg)
    out = result.to_dict()
    for key in ("single", "gaussian", "teleop", "random"):
        assert {"mean_steps", "std", "ci95"} <= set(out[key])
        assert out[key]["mean_steps"] > 0
    assert out["teleop"]["mean_steps"] == pytest.approx(32.0)
    assert out["teleop"]["std"] == pytest.approx(6.928, abs=1e-3)
    assert out["gaussian"]["mean_steps"] < out["single"]["mean_steps"] < out["random"]["mean_steps"]
    assert out["random"]["mean_steps"] > 500
    assert out["gaussian"]["softmax"]["mean_steps"] > out["gaussian"]["mean_steps"]
    # the greedy minimum: no test episode can beat the Manhattan distance to the goal
    assert out["gaussian"]["greedy"]["mean_steps"] >= 12
    assert out["dataset"]["frames"] == 96
    text = format_table1(result)
    assert "86.74" in text and "gaussian" in text


def test_errors() -> None:
    with pytest.raises(EvaluationError, match="not axis-aligned"):
        route_actions([(0, 0), (2, 2)])
    with pytest.raises(EvaluationError, match="routes\\[0\\]: ends at"):
        reproduce_table1(Table1Config(routes=(((0, 0), (0, 3)),), seeds=1, n_test=2))
    with pytest.raises(EvaluationError, match="primary_mode"):
        reproduce_table1(Table1Config(primary_mode="best"))


def test_both_activations_share_the_test_streams() -> None:
    # sigma = 0: the Gaussian is a delta, so both arms learn the same Q; with
    # common random numbers per seed and mode their test episodes are identical
    result = reproduce_table1(Table1Config(seeds=2, trials=30, n_test=20, sigma=0.0))
    single, gaussian = result.rows["single"], result.rows["gaussian"]
    for mode in ("greedy", "softmax"):
        assert gaussian[mode]["mean_steps"] == single[mode]["mean_steps"]
    assert gaussian["mean_steps"] == single["mean_steps"]
    assert gaussian["std"] == single["std"]

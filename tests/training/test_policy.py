"""Policy artifact: save / load round trip, acting on continuous states, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dockrl.errors import PolicyError
from dockrl.training.activation import GaussianActivation, SingleActivation
from dockrl.training.baselines import TabularBC
from dockrl.training.demos import Demonstration
from dockrl.training.policy import Policy
from dockrl.training.sarsa import SupervisedSarsa
from dockrl.training.sarsa_lambda import SarsaLambda

SPEC = {
    "variables": [
        {
            "name": "x",
            "feature": "observation.state",
            "range": [0, 4],
            "integer": True,
            "out_of_range": "error",
        },
        {
            "name": "y",
            "feature": "observation.state",
            "range": [0, 4],
            "integer": True,
            "out_of_range": "error",
        },
    ]
}
NAMES = ["UP", "DOWN", "LEFT", "RIGHT"]


def _demo() -> Demonstration:
    # (0,0) -> RIGHT x4 -> (4,0) -> UP x3 -> (4,3) -> UP reaches the goal (4,4)
    xs = [0, 1, 2, 3, 4, 4, 4, 4]
    ys = [0, 0, 0, 0, 0, 1, 2, 3]
    acts = [3, 3, 3, 3, 0, 0, 0, 0]
    rewards = [0.0] * 7 + [1.0]
    return Demonstration(np.array([xs, ys]).T, np.array(acts), np.array(rewards))


def _trained(model_cls: type[SupervisedSarsa] = SupervisedSarsa) -> Policy:
    model = model_cls(25, 4, GaussianActivation((5, 5), 0.85))
    model.fit([_demo()], trials=20)
    return Policy(model, SPEC, NAMES, training={"trials": 20}, source={"content_hash": "abc"})


@pytest.mark.parametrize("model_cls", [SupervisedSarsa, SarsaLambda])
def test_save_load_keeps_act_identical(tmp_path: Path, model_cls: type[SupervisedSarsa]) -> None:
    pol = _trained(model_cls)
    pol.save(tmp_path / "p")
    back = Policy.load(tmp_path / "p")
    assert back.algorithm == pol.algorithm
    assert back.action_names == NAMES
    np.testing.assert_array_equal(back.weights, pol.weights)
    states = np.array([[x, y] for x in range(5) for y in range(5)], dtype=np.float64)
    greedy = [pol.act(s) for s in states]
    assert greedy == [back.act(s) for s in states]
    r1, r2 = np.random.default_rng(3), np.random.default_rng(3)
    sampled = [pol.act(s, greedy=False, rng=r1) for s in states]
    assert sampled == [back.act(s, greedy=False, rng=r2) for s in states]
    np.testing.assert_array_equal(back.act_batch(states), np.array(greedy))
    cfg = json.loads((tmp_path / "p" / "config.json").read_text())
    assert cfg["activation"]["kind"] == "gaussian"
    assert cfg["source"] == {"content_hash": "abc"}
    assert cfg["hyperparameters"]["gamma"] == 0.65


MOVES = {0: (0, 1), 1: (0, -1), 2: (-1, 0), 3: (1, 0)}


def test_single_activation_follows_demonstrated_route() -> None:
    model = SupervisedSarsa(25, 4, SingleActivation((5, 5)))
    model.fit([_demo()], trials=20)
    pol = Policy(model, SPEC, NAMES)
    demo = _demo()
    for b, a in zip(demo.bins, demo.actions, strict=True):
        assert pol.act(b.astype(np.float64)) == a
        assert pol.act_bins(b) == a


def test_gaussian_policy_follows_straight_route_and_generalizes() -> None:
    # demo along y = 2 to the goal (4, 2); the Gaussian spreads RIGHT to y = 1 and 3
    demo = Demonstration(
        np.array([[0, 2], [1, 2], [2, 2], [3, 2]]), np.full(4, 3), np.array([0, 0, 0, 1.0])
    )
    model = SupervisedSarsa(25, 4, GaussianActivation((5, 5), 0.85))
    model.fit([demo], trials=30)
    pol = Policy(model, SPEC, NAMES)
    for x in range(4):
        assert pol.act(np.array([x, 2.0])) == 3
        assert pol.act(np.array([x, 1.0])) == 3
        assert pol.act(np.array([x, 3.0])) == 3


def test_bc_round_trip(tmp_path: Path) -> None:
    bc = TabularBC((5, 5), 4).fit([_demo()])
    pol = Policy(bc, SPEC, NAMES)
    pol.save(tmp_path / "bc")
    back = Policy.load(tmp_path / "bc")
    assert back.algorithm == "bc"
    assert back.act(np.array([0.0, 0.0])) == 3
    assert back.act(np.array([0.0, 4.0])) == pol.act(np.array([0.0, 4.0]))


def test_greedy_ties_lowest_index() -> None:
    pol = Policy(SupervisedSarsa(25, 4, SingleActivation((5, 5))), SPEC, NAMES)
    assert pol.act(np.array([2.0, 2.0])) == 0


def test_act_batch_with_absent_markers_matches_act(tmp_path: Path) -> None:
    # a backward docking policy: NaN = marker not detected (the absent bin)
    from dockrl.datasets.spec.discretizer import load_preset

    disc = load_preset("dock-backward").discretizer
    act = GaussianActivation(disc.shape, 0.85, absent_bin=disc.absent_bin)
    model = SupervisedSarsa(act.n_states, 6, act)
    model.weights[:] = np.random.default_rng(2).normal(size=model.weights.shape)
    Policy(model, disc.to_dict(), ["F", "B", "L", "R", "TL", "TR"]).save(tmp_path / "p")
    pol = Policy.load(tmp_path / "p")
    states = np.array(
        [
            [20.0, 20.0, 1.6],
            [np.nan, 15.0, 1.7],
            [18.0, np.nan, 1.4],
            [np.nan, np.nan, 1.57],
            [14.0, 13.5, 1.55],
        ]
    )
    expected = [pol.act(s) for s in states]
    np.testing.assert_array_equal(pol.act_batch(states), expected)
    for s in states:
        np.testing.assert_allclose(
            pol.model.q_batch(pol.bins(s)[None, :])[0], pol.q_values(s), rtol=1e-12
        )
    r1, r2 = np.random.default_rng(5), np.random.default_rng(5)
    sampled = pol.act_batch(states, greedy=False, rng=r1)
    assert sampled.shape == (len(states),)
    assert set(sampled.tolist()) <= set(range(6))
    assert np.array_equal(sampled, pol.act_batch(states, greedy=False, rng=r2))


def test_errors(tmp_path: Path) -> None:
    with pytest.raises(
        PolicyError, match=r"config\.json: no such policy config \(not a policy directory\?\)"
    ):
        Policy.load(tmp_path)
    pol = _trained()
    pol.save(tmp_path / "p")
    cfg_path = tmp_path / "p" / "config.json"
    cfg = json.loads(cfg_path.read_text())
    cfg["algorithm"] = "dqn"
    cfg_path.write_text(json.dumps(cfg))
    with pytest.raises(PolicyError, match="algorithm: expected one of"):
        Policy.load(tmp_path / "p")
    cfg["algorithm"] = "sarsa"
    cfg["shape"] = [6, 6]
    cfg_path.write_text(json.dumps(cfg))
    with pytest.raises(PolicyError, match="weights: shape"):
        Policy.load(tmp_path / "p")
    cfg_path.write_text("{")
    with pytest.raises(PolicyError, match=r"config\.json: line 1: not valid JSON"):
        Policy.load(tmp_path / "p")
    with pytest.raises(PolicyError, match="actions: 3 names"):
        Policy(SupervisedSarsa(25, 4, SingleActivation((5, 5))), SPEC, NAMES[:3])
    with pytest.raises(PolicyError, match="policy: state:"):
        pol.act(np.array([9.0, 0.0]))

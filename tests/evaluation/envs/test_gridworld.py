"""Grid world: env dynamics, vectorized evaluator against the env, trap analysis."""

from __future__ import annotations

import numpy as np
import pytest

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.gridworld import (
    DOWN,
    LEFT,
    RIGHT,
    UP,
    GridWorld,
    GridWorldEnv,
    action_probs,
    evaluate_q,
    greedy_analysis,
)


def test_env_dynamics_and_reward() -> None:
    env = GridWorldEnv(size=5, goal=(2, 4))
    obs, info = env.reset(seed=0, options={"start_pose": [2, 2]})
    assert obs.dtype == np.float32 and obs.tolist() == [2.0, 2.0]
    obs, r, term, trunc, info = env.step(LEFT)
    assert obs.tolist() == [1.0, 2.0] and r == 0.0 and not term
    env.reset(options={"start_pose": [0, 0]})
    obs, _, _, _, info = env.step(DOWN)  # into the wall: stay
    assert obs.tolist() == [0.0, 0.0] and info["hit_wall"]
    env.reset(options={"start_pose": [2, 3]})
    obs, r, term, trunc, info = env.step(UP)
    assert (r, term, trunc, info["outcome"]) == (1.0, True, False, "success")
    assert env.unwrapped.action_names == ("UP", "DOWN", "LEFT", "RIGHT")


def test_env_random_starts_avoid_goal_and_cap() -> None:
    env = GridWorldEnv(size=3, goal=(1, 1), max_steps=2)
    starts = {tuple(env.reset(seed=s)[0].tolist()) for s in range(60)}
    assert (1.0, 1.0) not in starts and len(starts) == 8
    env.reset(options={"start_pose": [0, 0]})
    env.step(DOWN)
    _, _, term, trunc, info = env.step(DOWN)
    assert trunc and not term and info["outcome"] == "aborted"


def test_wall_end_mode() -> None:
    env = GridWorldEnv(size=3, goal=(2, 2), wall="end")
    env.reset(options={"start_pose": [0, 0]})
    _, _, term, _, info = env.step(LEFT)
    assert term and info["outcome"] == "aborted"


def test_vectorized_greedy_matches_env() -> None:
    world = GridWorld(size=6, goal=(5, 5))
    rng = np.random.default_rng(0)
    q = rng.normal(size=(4, 36))
    q[RIGHT] += 0.5  # mostly right, then up along x = 5
    q[UP, 30:36] += 5.0
    starts = world.random_starts(30, rng)
    res = evaluate_q(q, world, starts, mode="greedy", max_steps=50)
    env = GridWorldEnv(size=6, goal=(5, 5), max_steps=50)
    for k, start in enumerate(starts):
        obs, _ = env.reset(options={"start_pose": start.tolist()})
        steps = 0
        while True:
            s = int(obs[0]) * 6 + int(obs[1])
            obs, _, term, trunc, _ = env.step(int(np.argmax(q[:, s])))
            steps += 1
            if term or trunc:
                break
        assert res.steps[k] == steps
        assert res.reached[k] == term
    assert res.n_capped == int((~res.reached).sum())


def test_random_policy_statistics() -> None:
    world = GridWorld(size=5, goal=(2, 4))
    rng = np.random.default_rng(1)
    starts = np.tile([[2, 3]], (4000, 1))
    res = evaluate_q(np.zeros((4, 25)), world, starts, mode="softmax", rng=rng)
    # first step reaches the goal with probability 1/4
    assert np.mean(res.steps == 1) == pytest.approx(0.25, abs=0.03)
    assert res.reached.all() and res.agent_steps == int(res.steps.sum())


def test_modes_probabilities() -> None:
    q = np.array([[0.0, 0.002], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    np.testing.assert_allclose(action_probs(q, "greedy-random", 500.0)[:, 0], 0.25)
    assert action_probs(q, "greedy", 500.0)[:, 0].tolist() == [1.0, 0.0, 0.0, 0.0]
    soft = action_probs(q, "softmax", 500.0)[:, 1]
    assert soft[0] == pytest.approx(np.e / (np.e + 3))


def test_greedy_analysis_finds_wall_pushers_and_cycles() -> None:
    world = GridWorld(size=4, goal=(3, 3))
    q = np.zeros((4, 16))
    q[RIGHT] = 1.0
    q[UP, 12:16] = 2.0  # x = 3 column goes up to the goal
    ok = greedy_analysis(q, world)
    assert ok.trap_states == 0
    assert ok.steps_to_goal[0] == 6  # (0,0): 3 right + 3 up
    q2 = np.zeros((4, 16))
    q2[RIGHT, [0, 4]] = 1.0  # (0,0)->(1,0), (1,0)->(0,0): a 2-cycle
    q2[LEFT, [4]] = 2.0
    q2[UP] = 0.5
    q2[UP, [0, 4]] = 0.0
    g = greedy_analysis(q2, world)
    assert g.cycle_states == 2
    assert g.wall_pushers == 3  # (0,3), (1,3), (2,3) push UP into the top wall forever
    assert g.trap_states == 12  # every cell with x < 3; only the x = 3 column reaches the goal
    assert g.steps_to_goal[12:].tolist() == [3, 2, 1, 0]
    res = evaluate_q(q2, world, np.array([[0, 0]]), mode="greedy", max_steps=100)
    assert res.n_capped == 1 and res.steps[0] == 100


def test_errors() -> None:
    with pytest.raises(EvaluationError, match=r"goal: .* outside"):
        GridWorld(size=5, goal=(5, 0))
    with pytest.raises(EvaluationError, match="wall: expected one of"):
        GridWorld(wall="wrap")
    world = GridWorld(size=5, goal=(0, 0))
    with pytest.raises(EvaluationError, match=r"q: expected shape \(4, 25\)"):
        evaluate_q(np.zeros((4, 24)), world, np.array([[1, 1]]))
    with pytest.raises(EvaluationError, match="mode: expected one of"):
        evaluate_q(np.zeros((4, 25)), world, np.array([[1, 1]]), mode="epsilon")
    env = GridWorldEnv(size=5, goal=(4, 4))
    with pytest.raises(EvaluationError, match=r"start_pose: .* outside"):
        env.reset(options={"start_pose": [9, 9]})
    env.reset(seed=0)
    with pytest.raises(EvaluationError, match=r"action: 7 not in 0..3"):
        env.step(7)


def test_groups_do_not_depend_on_each_other() -> None:
    from dockrl.evaluation.envs.gridworld import evaluate_q_groups

    world = GridWorld(size=6, goal=(5, 5))
    q = np.zeros((4, 36))
    a, b = (
        world.random_starts(50, np.random.default_rng(0)),
        world.random_starts(70, np.random.default_rng(1)),
    )
    both = evaluate_q_groups(
        q, world, [a, b], [np.random.default_rng(5), np.random.default_rng(6)], block=16
    )
    alone = evaluate_q_groups(q, world, [b], [np.random.default_rng(6)], block=16)
    np.testing.assert_array_equal(both[1].steps, alone[0].steps)
    assert both[0].agent_steps == int(both[0].steps.sum())
    with pytest.raises(EvaluationError, match="rngs: 1 generators for 2 groups"):
        evaluate_q_groups(q, world, [a, b], [np.random.default_rng(0)])

"""Tests of policy rollouts (evaluate_policy) on a tiny picklable toy env."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dockrl.errors import EvaluationError
from dockrl.evaluation.rollouts import (
    EnvSpec,
    EvaluationResult,
    evaluate_policy,
    load_trajectories,
    run_episode,
)


class LineEnv:
    """1-D corridor: goal at x=5, start in [0, 4], perceived x with noise.

    Actions: 0 = F (+1), 1 = B (-1), 2 = TL (stay). Leaving [-1, 7] aborts;
    reaching 5 succeeds; "false positive" when staying (TL) at 4.
    """

    action_names = ("F", "B", "TL")

    def __init__(self, noise: float = 0.3) -> None:
        self.noise = noise
        self.unwrapped = self
        self.x = 0
        self.rng = np.random.default_rng(0)

    def _obs(self) -> np.ndarray:
        return np.array([self.x + self.rng.normal(0, self.noise)], dtype=np.float64)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        self.rng = np.random.default_rng(seed)
        if options and "pose" in options:
            self.x = int(options["pose"][0])
        else:
            self.x = int(self.rng.integers(0, 5))
        return self._obs(), {"true_pose": [float(self.x), 0.0, 0.0]}

    def step(self, a: int) -> Any:
        self.x += {0: 1, 1: -1, 2: 0}[a]
        info: dict[str, Any] = {"true_pose": [float(self.x), 0.0, 0.0]}
        terminated = False
        if self.x == 5:
            terminated, info["outcome"] = True, "success"
        elif self.x == 4 and a == 2:
            terminated, info["outcome"] = True, "false_positive"
        elif not -1 <= self.x <= 7:
            terminated, info["outcome"] = True, "aborted"
        return self._obs(), float(self.x == 5), terminated, False, info

    def close(self) -> None:
        pass


def make_line_env() -> LineEnv:
    return LineEnv()


class NoisyPolicy:
    """Moves toward 5 by the perceived x, random action 80% of the time (uses rng)."""

    action_names = ("F", "B", "TL")

    def act(self, state: Any, *, greedy: bool = True, rng: Any = None) -> int:
        assert rng is not None
        if rng.random() < 0.8:
            return int(rng.integers(0, 3))
        return 0 if state[0] < 5 else 1


class ReversedPolicy(NoisyPolicy):
    """Same policy, actions listed in another order: indices must be remapped."""

    action_names = ("B", "F", "TL")

    def act(self, state: Any, *, greedy: bool = True, rng: Any = None) -> int:
        a = super().act(state, greedy=greedy, rng=rng)
        return {0: 1, 1: 0, 2: 2}[a]


def _outcomes(res: EvaluationResult) -> list[tuple[str, int, int]]:
    return [(e.outcome, e.steps, e.seed) for e in res.episodes]


def test_results_identical_for_1_and_2_workers() -> None:
    one = evaluate_policy(NoisyPolicy(), make_line_env, 12, seed=7, workers=1)
    two = evaluate_policy(NoisyPolicy(), make_line_env, 12, seed=7, workers=2)
    assert _outcomes(one) == _outcomes(two)
    assert [e.perceived for e in one.episodes] == [e.perceived for e in two.episodes]
    assert one.summary() == two.summary()


def test_seed_changes_results_and_prefix_is_stable() -> None:
    a = evaluate_policy(NoisyPolicy(), make_line_env, 20, seed=1)
    b = evaluate_policy(NoisyPolicy(), make_line_env, 20, seed=2)
    assert _outcomes(a) != _outcomes(b)
    # episode i depends only on (seed, i): a shorter run is a prefix
    c = evaluate_policy(NoisyPolicy(), make_line_env, 5, seed=1)
    assert _outcomes(c) == _outcomes(a)[:5]


def wilson_95(k: int, n: int) -> list[float]:
    """The Wilson score interval, written out independently of dockrl.evaluation.metrics."""
    z = 1.959963984540054
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return [centre - half, centre + half]


def test_summary_counts_and_intervals() -> None:
    res = evaluate_policy(NoisyPolicy(), make_line_env, 30, seed=3)
    s = res.summary()
    assert s["episodes"] == 30
    for outcome in ("success", "false_positive", "aborted"):
        assert s[outcome] == sum(e.outcome == outcome for e in res.episodes)
    steps = [e.steps for e in res.episodes if e.outcome == "success"]
    assert s["mean_steps_success"] == pytest.approx(np.mean(steps))
    assert s["std_steps_success"] == pytest.approx(np.std(steps, ddof=1))
    assert s["success_ci"] == pytest.approx(wilson_95(s["success"], 30), abs=1e-9)
    assert s["aborted_ci"] == pytest.approx(wilson_95(s["aborted"], 30), abs=1e-9)
    assert 0 < s["success"] < 30 and s["aborted"] > 0 and s["false_positive"] > 0


def test_trajectory_shapes_and_poses() -> None:
    res = evaluate_policy(NoisyPolicy(), make_line_env, 3, seed=0)
    for ep in res.episodes:
        assert len(ep.actions) == ep.steps
        assert len(ep.true_poses) == len(ep.perceived) == ep.steps + 1
        assert set(ep.actions) <= {"F", "B", "TL"}
        x = ep.true_poses[0][0]
        for a, pose in zip(ep.actions, ep.true_poses[1:], strict=True):
            x += {"F": 1, "B": -1, "TL": 0}[a]
            assert pose[0] == x
        if ep.outcome == "success":
            assert ep.true_poses[-1][0] == 5.0


def test_starts_fix_start_poses_and_cycle() -> None:
    res = evaluate_policy(NoisyPolicy(), make_line_env, 4, seed=0, starts=[[1, 0, 0], [3, 0, 0]])
    assert [e.start[0] for e in res.episodes] == [1.0, 3.0, 1.0, 3.0]


def test_action_names_remapped_by_name() -> None:
    a = evaluate_policy(NoisyPolicy(), make_line_env, 6, seed=5)
    b = evaluate_policy(ReversedPolicy(), make_line_env, 6, seed=5)
    assert _outcomes(a) == _outcomes(b)
    assert [e.actions for e in a.episodes] == [e.actions for e in b.episodes]


def test_unknown_policy_action_raises() -> None:
    class Bad(NoisyPolicy):
        action_names = ("F", "B", "JUMP")

    with pytest.raises(EvaluationError, match=r"policy: action_names: \['JUMP'\]"):
        evaluate_policy(Bad(), make_line_env, 1, seed=0)


def test_max_steps_aborts() -> None:
    class Stay(NoisyPolicy):
        def act(self, state: Any, *, greedy: bool = True, rng: Any = None) -> int:
            return 2

    res = evaluate_policy(Stay(), make_line_env, 2, seed=0, max_steps=7, starts=[[0, 0, 0]])
    assert [(e.outcome, e.steps) for e in res.episodes] == [("aborted", 7)] * 2


def test_trajectories_roundtrip(tmp_path: Path) -> None:
    res = evaluate_policy(NoisyPolicy(), make_line_env, 3, seed=0)
    path = res.save_trajectories(tmp_path / "out" / "trajectories.jsonl")
    back = load_trajectories(path)
    assert [e.to_dict() for e in back] == [e.to_dict() for e in res.episodes]


def test_bad_trajectories_file(tmp_path: Path) -> None:
    bad = tmp_path / "t.jsonl"
    bad.write_text('{"index": 0}\n')
    with pytest.raises(EvaluationError, match=r"t.jsonl: line 1: not an episode record"):
        load_trajectories(bad)
    with pytest.raises(EvaluationError, match=r"missing.jsonl: no such trajectories file"):
        load_trajectories(tmp_path / "missing.jsonl")


def test_bad_arguments() -> None:
    with pytest.raises(EvaluationError, match=r"n_eval_episodes: must be >= 0"):
        evaluate_policy(NoisyPolicy(), make_line_env, -1, seed=0)
    with pytest.raises(EvaluationError, match=r"workers: must be >= 1"):
        evaluate_policy(NoisyPolicy(), make_line_env, 1, seed=0, workers=0)
    with pytest.raises(EvaluationError, match=r"starts: empty list"):
        evaluate_policy(NoisyPolicy(), make_line_env, 1, seed=0, starts=[])


def test_unknown_env_id() -> None:
    with pytest.raises(EvaluationError, match=r"env: dockrl/Nope-v0: cannot make it"):
        evaluate_policy(NoisyPolicy(), "dockrl/Nope-v0", 1, seed=0)


def test_unknown_outcome_raises() -> None:
    class Weird(LineEnv):
        def step(self, a: int) -> Any:
            obs, r, _t, tr, info = super().step(a)
            info["outcome"] = "exploded"
            return obs, r, True, tr, info

    with pytest.raises(EvaluationError, match=r"info.outcome: unknown outcome 'exploded'"):
        run_episode(Weird(), NoisyPolicy(), 0, np.random.SeedSequence(0))


def test_env_spec_resolves_short_names() -> None:
    assert EnvSpec.resolve("gridworld").env_id == "dockrl/GridWorld-v0"
    assert EnvSpec.resolve("dockrl/X-v0", perception="rendered").kwargs == {
        "perception": "rendered"
    }


class RecordingRandomPolicy:
    """Uniformly random actions from the rollout's generator; remembers what it saw."""

    action_names = ("F", "B", "L", "R", "TL", "TR")

    def __init__(self) -> None:
        self.seen: list[np.ndarray] = []

    def act(self, state: Any, *, greedy: bool = True, rng: Any = None) -> int:
        self.seen.append(np.array(state))
        return int(rng.integers(0, 6))


def test_real_backward_env_absent_is_nan_and_workers_agree() -> None:
    pol = RecordingRandomPolicy()
    one = evaluate_policy(pol, "dock-backward", 4, seed=11, max_steps=25)
    two = evaluate_policy(
        RecordingRandomPolicy(), "dock-backward", 4, seed=11, max_steps=25, workers=2
    )
    assert _outcomes(one) == _outcomes(two)
    assert one.env_id == "dockrl/DockBackward-v0"
    seen = np.array(pol.seen)
    assert seen.shape[1] == 3
    assert not (seen[:, :2] == -1.0).any()  # ABSENT never reaches the policy
    for ep in one.episodes:
        assert len(ep.true_poses[0]) == 3 and len(ep.actions) == ep.steps
        assert ep.outcome in ("success", "false_positive", "aborted")


def test_real_forward_env_start_pose() -> None:
    res = evaluate_policy(
        RecordingRandomPolicy(),
        "dock-forward",
        2,
        seed=0,
        starts=[[0.4, 0.0, 3.14159]],
        max_steps=3,
    )
    assert [round(e.start[0], 6) for e in res.episodes] == [0.4, 0.4]


def test_observation_to_state_maps_absent_to_nan() -> None:
    from dockrl.evaluation.envs.docking.envs import DockBackwardEnv, DockForwardEnv
    from dockrl.evaluation.rollouts import observation_to_state

    back = observation_to_state(DockBackwardEnv(), np.array([-1.0, 20.0, 1.5]))
    assert np.isnan(back[0]) and back[1:].tolist() == [20.0, 1.5]
    fwd = observation_to_state(DockForwardEnv(), np.array([-1.0, 2.0, 0.1]))
    assert fwd.tolist() == [-1.0, 2.0, 0.1]


class QPolicy:
    """Fixed net activations; act() by the policy's own rules (ties -> lowest index)."""

    action_names = ("F", "B", "TL")

    def __init__(self, q: list[float]) -> None:
        self.q = np.array(q)

    def q_values(self, state: Any) -> np.ndarray:
        return self.q

    def act(self, state: Any, *, greedy: bool = True, rng: Any = None) -> int:
        if greedy:
            return int(np.argmax(self.q))
        return int(rng.integers(0, 3))


def test_select_action_modes() -> None:
    from dockrl.training.selection import select_action

    rng = np.random.default_rng(0)
    s = np.zeros(1)
    tied = QPolicy([0.0, 0.0, 0.0])
    picks = {select_action(tied, s, "greedy-random", rng) for _ in range(60)}
    assert picks == {0, 1, 2}  # unlearnt state: random
    assert {select_action(tied, s, "greedy", rng) for _ in range(20)} == {0}
    two = QPolicy([0.0, 0.3, 0.3])
    assert {select_action(two, s, "greedy-random", rng) for _ in range(40)} == {1, 2}
    assert {
        select_action(QPolicy([0.0, 0.0, 0.2]), s, "greedy-random", rng) for _ in range(10)
    } == {2}
    assert len({select_action(tied, s, "softmax", rng) for _ in range(60)}) == 3
    with pytest.raises(EvaluationError, match=r"selection: expected one of"):
        evaluate_policy(NoisyPolicy(), make_line_env, 1, seed=0, selection="best")

"""Supervised SARSA: Eqs. 3, 6, 7 against hand-computed values, replay order, errors."""

from __future__ import annotations

import numpy as np
import pytest

from dockrl.errors import TrainingError
from dockrl.training.activation import GaussianActivation, SingleActivation
from dockrl.training.demos import Demonstration
from dockrl.training.sarsa import SupervisedSarsa, td_error, trial_order
from dockrl.training.selection import select_actions, softmax_probs

RIGHT = 1


def chain_demo() -> Demonstration:
    # 3-state chain 0 -> 1 -> 2 -> goal, always action RIGHT (1), reward after the last move
    return Demonstration(np.array([[0], [1], [2]]), np.full(3, RIGHT), np.array([0.0, 0.0, 1.0]))


def test_chain_delta_and_weights_by_hand() -> None:
    m = SupervisedSarsa(3, 2, SingleActivation((3,)), gamma=0.65, epsilon=0.5)
    m.fit([chain_demo()], trials=1)
    # trial 1: t=0: delta = 0.65*0 - 0 = 0; t=1: 0; t=2: delta = 1 - 0 -> W[1,2] = 0.5
    np.testing.assert_allclose(m.weights, [[0, 0, 0], [0, 0, 0.5]])
    m.fit([chain_demo()], trials=1)
    # trial 2: t=0: 0; t=1: delta = 0.65*0.5 - 0 = 0.325 -> W[1,1] = 0.1625;
    # t=2: delta = 1 - 0.5 -> W[1,2] = 0.75
    np.testing.assert_allclose(m.weights, [[0, 0, 0], [0, 0.1625, 0.75]])
    m.fit([chain_demo()], trials=1)
    # trial 3: t=0: delta = 0.65*0.1625 -> W[1,0] = 0.5*0.105625 = 0.0528125;
    # t=1: delta = 0.65*0.75 - 0.1625 = 0.325 -> W[1,1] = 0.325; t=2: W[1,2] = 0.875
    np.testing.assert_allclose(m.weights, [[0, 0, 0], [0.0528125, 0.325, 0.875]])


def test_converges_to_discounted_values() -> None:
    m = SupervisedSarsa(3, 2, SingleActivation((3,)))
    m.fit([chain_demo()], trials=200)
    np.testing.assert_allclose(m.weights[RIGHT], [0.65**2, 0.65, 1.0], atol=1e-6)
    assert np.all(m.weights[0] == 0.0)  # never-taken action stays unlearned


def test_gaussian_update_is_delta_times_activation() -> None:
    act = GaussianActivation((5,), 0.85)
    m = SupervisedSarsa(5, 2, act, epsilon=0.5)
    demo = Demonstration(np.array([[2]]), np.array([RIGHT]), np.array([1.0]))
    m.fit([demo], trials=1)
    idx, w = act.sparse([2])
    expected = np.zeros(5)
    expected[idx] = 0.5 * 1.0 * w  # Delta W = eps * delta * a * s with delta = r - 0
    np.testing.assert_allclose(m.weights[RIGHT], expected)
    assert m.q_values([2])[RIGHT] == pytest.approx(0.5 * float(w @ w))
    # second trial: delta = 1 - Q(s, a)
    q = m.q_values([2])[RIGHT]
    m.fit([demo], trials=1)
    np.testing.assert_allclose(m.weights[RIGHT][idx], expected[idx] + 0.5 * (1 - q) * w)


def test_td_error_cases() -> None:
    assert td_error(0.3, 0.0, 0.4, 0.5) == pytest.approx(0.5 * 0.4 - 0.3)
    assert td_error(0.3, 1.0, 0.4, 0.5) == pytest.approx(0.7)  # no bootstrap at r = 1
    assert td_error(0.3, 0.0, None, 0.5) == pytest.approx(-0.3)  # unrewarded end


@pytest.mark.parametrize("learner", ["sarsa", "sarsa-lambda", "online"])
def test_every_learner_updates_with_the_one_td_error(learner: str, monkeypatch) -> None:
    # each learner's deltas come from sarsa.td_error: replace it by a spy and count
    import dockrl.training.online as online_mod
    import dockrl.training.sarsa as sarsa_mod
    import dockrl.training.sarsa_lambda as lambda_mod
    from dockrl.training.sarsa_lambda import SarsaLambda

    calls: list[tuple[float, float | None]] = []

    def spy(q_sa: float, reward: float, q_next: float | None, gamma: float) -> float:
        calls.append((reward, q_next))
        return td_error(q_sa, reward, q_next, gamma)

    for mod in (sarsa_mod, lambda_mod, online_mod):
        monkeypatch.setattr(mod, "td_error", spy)
    demo = Demonstration(np.array([[0], [1], [2]]), np.array([1, 1, 1]), np.array([0.0, 0.0, 1.0]))
    if learner == "online":
        from dockrl.training.online import fine_tune

        class Line:
            def reset(self, seed=None):
                self.x = 0
                return np.array([0.0]), {}

            def step(self, a):
                self.x += 1
                return np.array([float(self.x)]), float(self.x == 2), self.x == 2, False, {}

        class Cells:
            def digitize(self, states):
                return np.asarray(states, dtype=np.int64).reshape(1)

        m = SupervisedSarsa(3, 2, SingleActivation((3,)))
        report = fine_tune(m, Line(), Cells(), 2, seed=0)
        assert len(calls) == report.updates == 4
        assert [r for r, _ in calls] == [0.0, 1.0, 0.0, 1.0]
        return
    cls = SupervisedSarsa if learner == "sarsa" else SarsaLambda
    m = cls(3, 2, SingleActivation((3,)), gamma=0.5)
    report = m.fit([demo], trials=2)
    assert len(calls) == report.updates == 6
    assert [q is None for _, q in calls[:3]] == [False, False, True]  # no bootstrap at the goal
    assert m.weights[1, 2] == pytest.approx(0.5 + 0.25)  # delta 1 - 0, then 1 - 0.5


def test_softmax_large_beta_does_not_overflow() -> None:
    p = softmax_probs([0.9, 1.0, 0.0], 500.0)
    assert np.all(np.isfinite(p)) and p.sum() == pytest.approx(1.0)
    assert p[1] == pytest.approx(1.0)
    rng = np.random.default_rng(0)
    h = np.tile([0.0, 0.001, 0.0, 0.0], (20000, 1))
    picks = select_actions(h, greedy=False, beta=500.0, rng=rng)
    frac = np.bincount(picks, minlength=4) / len(picks)
    expected = softmax_probs(h[0], 500.0)
    np.testing.assert_allclose(frac, expected, atol=0.02)


def test_act_greedy_and_sampled() -> None:
    m = SupervisedSarsa(3, 2, SingleActivation((3,)))
    m.fit([chain_demo()], trials=50)
    assert [m.act([s]) for s in range(3)] == [RIGHT] * 3
    rng = np.random.default_rng(1)
    assert m.act([2], greedy=False, rng=rng) == RIGHT  # Q difference 1.0 at beta 500


def test_trial_orders() -> None:
    assert trial_order(2, 5, "cyclic", None).tolist() == [0, 1, 0, 1, 0]
    a = trial_order(4, 8, "shuffled", 7)
    assert sorted(a[:4].tolist()) == [0, 1, 2, 3] and sorted(a[4:].tolist()) == [0, 1, 2, 3]
    np.testing.assert_array_equal(a, trial_order(4, 8, "shuffled", 7))


def test_shuffled_fit_is_reproducible() -> None:
    demos = [chain_demo(), Demonstration(np.array([[1]]), np.array([0]), np.array([1.0]))]
    ws = []
    for _ in range(2):
        m = SupervisedSarsa(3, 2, GaussianActivation((3,), 0.85))
        report = m.fit(demos, trials=10, order="shuffled", seed=3)
        ws.append(m.weights.copy())
    np.testing.assert_array_equal(ws[0], ws[1])
    assert report.updates == 5 * 3 + 5 * 1


def test_q_table_matches_q_values() -> None:
    m = SupervisedSarsa(12, 2, GaussianActivation((4, 3), 0.85))
    m.weights[:] = np.random.default_rng(0).normal(size=(2, 12))
    table = m.q_table(chunk=5)
    for s in range(12):
        np.testing.assert_allclose(table[:, s], m.q_values([s // 3, s % 3]))


def test_q_batch_and_q_table_with_absent_values_match_q_values() -> None:
    # variables 0 and 1 have an absent value (bin 3), variable 2 none
    act = GaussianActivation((4, 4, 3), 0.85, absent_bin=(3, 3, None))
    m = SupervisedSarsa(act.n_states, 3, act)
    m.weights[:] = np.random.default_rng(1).normal(size=(3, act.n_states))
    bins = np.array([[0, 1, 2], [3, 1, 0], [2, 3, 1], [3, 3, 2]])
    q = m.q_batch(bins)
    for k, b in enumerate(bins):
        np.testing.assert_allclose(q[k], m.q_values(b), rtol=1e-12)
    table = m.q_table(chunk=7)
    for s, cell in enumerate(np.ndindex(*act.shape)):
        np.testing.assert_allclose(table[:, s], m.q_values(cell), rtol=1e-12)


def test_errors() -> None:
    act = SingleActivation((3,))
    with pytest.raises(TrainingError, match="n_states: 4 but the activation covers 3"):
        SupervisedSarsa(4, 2, act)
    with pytest.raises(TrainingError, match="gamma"):
        SupervisedSarsa(3, 2, act, gamma=1.5)
    with pytest.raises(TrainingError, match="epsilon"):
        SupervisedSarsa(3, 2, act, epsilon=0.0)
    with pytest.raises(TrainingError, match="beta"):
        SupervisedSarsa(3, 2, act, beta=float("inf"))
    m = SupervisedSarsa(3, 2, act)
    with pytest.raises(TrainingError, match="order: expected one of"):
        m.fit([chain_demo()], order="random")
    with pytest.raises(TrainingError, match="none given"):
        m.fit([])
    bad = Demonstration(np.array([[0]]), np.array([5]), np.array([1.0]), episode_index=4)
    with pytest.raises(TrainingError, match=r"episode 4: action_index: values outside 0..1"):
        m.fit([bad])
    with pytest.raises(TrainingError, match="weights: expected shape"):
        SupervisedSarsa(3, 2, act, weights=np.zeros((3, 3)))


def test_million_states_update_is_local() -> None:
    act = GaussianActivation((100, 100, 100), 0.85)
    m = SupervisedSarsa(10**6, 6, act)
    demo = Demonstration(np.array([[50, 50, 50], [50, 50, 51]]), np.array([0, 0]), [0.0, 1.0])
    m.fit([demo], trials=5)
    touched = np.flatnonzero(m.weights[0])
    assert 0 < len(touched) <= 2 * len(act.offsets)
    assert np.all(m.weights[1:] == 0.0)
    assert m.act([50, 50, 51]) == 0

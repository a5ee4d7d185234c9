import math

import numpy as np
import pytest

from dockrl.errors import EvaluationError
from dockrl.evaluation.metrics import step_stats, wilson_interval


def test_wilson_matches_closed_form_and_brackets_rate():
    lo, hi = wilson_interval(6, 10)
    assert lo < 0.6 < hi
    assert lo == pytest.approx(0.3127, abs=1e-3)
    assert hi == pytest.approx(0.8318, abs=1e-3)


def test_wilson_rejects_impossible_counts():
    with pytest.raises(EvaluationError, match="successes=11, n=10"):
        wilson_interval(11, 10)


def test_step_stats_reproduces_paper_ci_convention():
    # Table 1: STD 107.59 with 100 test trials -> 95%CI 21.09
    s = step_stats([0.0] * 50 + [1.0] * 50)
    assert s.ci95 == pytest.approx(1.96 * s.std / 10, rel=1e-3)
    assert math.isclose(1.959964 * 107.59 / 10, 21.09, abs_tol=0.01)


def test_paired_difference_contains_the_estimate_and_is_antisymmetric():
    from dockrl.evaluation.metrics import paired_difference

    rng = np.random.default_rng(0)
    for _ in range(50):
        n = int(rng.integers(1, 60))
        a = (rng.random(n) < rng.random()).tolist()
        b = (rng.random(n) < rng.random()).tolist()
        d, r = paired_difference(a, b), paired_difference(b, a)
        assert -1.0 <= d.low <= d.diff <= d.high <= 1.0
        assert d.diff == pytest.approx(-r.diff)
        assert (d.low, d.high) == pytest.approx((-r.high, -r.low))
        assert d.diff == pytest.approx((d.wins - d.losses) / n)


def test_paired_difference_is_narrower_than_unpaired_when_pairs_agree():
    from dockrl.evaluation.metrics import paired_difference, wilson_interval

    a = [True] * 150 + [False] * 50
    b = [True] * 140 + [False] * 10 + [False] * 50  # 10 discordant pairs, all wins for a
    d = paired_difference(a, b)
    assert d.wins == 10 and d.losses == 0 and d.low > 0
    # two independent Wilson intervals of 0.75 and 0.70 overlap: unpaired, no difference shows
    assert wilson_interval(140, 200)[1] > wilson_interval(150, 200)[0]


def test_paired_difference_and_mean_interval_edge_cases():
    from dockrl.evaluation.metrics import mean_interval, paired_difference

    with pytest.raises(EvaluationError, match=r"need one pair per episode, got 2 and 1"):
        paired_difference([True, False], [True])
    assert paired_difference([], []).n == 0
    assert mean_interval([0.5]) == (0.5, 0.5, 0.5)
    m, lo, hi = mean_interval([0.1, 0.3, 0.2, 0.4, 0.5])
    assert m == pytest.approx(0.3) and lo < m < hi
    assert hi - m == pytest.approx(2.776 * np.std([0.1, 0.3, 0.2, 0.4, 0.5], ddof=1) / 5**0.5)

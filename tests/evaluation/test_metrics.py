import math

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

"""Tests of dockrl.evaluation.envs.outcome: the one outcome rule of rollouts and teleop."""

from __future__ import annotations

import pytest

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.outcome import episode_outcome


@pytest.mark.parametrize(
    ("terminated", "truncated", "info", "expected"),
    [
        (True, False, {}, ("success", None)),
        (False, True, {}, ("aborted", "max_steps")),
        (
            True,
            False,
            {"outcome": "false_positive", "abort_reason": None},
            ("false_positive", None),
        ),
        (
            False,
            True,
            {"outcome": "aborted", "abort_reason": "max_steps"},
            ("aborted", "max_steps"),
        ),
        (
            True,
            False,
            {"outcome": "aborted", "abort_reason": "collision"},
            ("aborted", "collision"),
        ),
        (True, False, {"outcome": "aborted"}, ("aborted", None)),  # terminated: no cap reason
    ],
)
def test_the_env_says_or_the_flags_decide(terminated, truncated, info, expected):
    assert episode_outcome(terminated, truncated, info) == expected


def test_an_unknown_outcome_is_an_error():
    with pytest.raises(EvaluationError, match=r"env: info\.outcome: unknown outcome 'docked'"):
        episode_outcome(True, False, {"outcome": "docked"})


def test_teleop_and_rollouts_share_the_rule():
    import dockrl.evaluation.envs.docking.teleop as teleop
    import dockrl.evaluation.rollouts as rollouts

    assert teleop.episode_outcome is rollouts.episode_outcome is episode_outcome

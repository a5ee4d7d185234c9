"""The one outcome rule of an episode, for evaluation rollouts and tele-operation.

An env reports the end of an episode in ``info["outcome"]`` (one of
:data:`OUTCOMES`) and ``info["abort_reason"]``; an env that does not is read as
``success`` when it terminated and ``aborted`` when it was truncated
(``abort_reason`` ``max_steps``). An outcome outside :data:`OUTCOMES` is an
:class:`~dockrl.errors.EvaluationError`.

>>> episode_outcome(True, False, {})
('success', None)
>>> episode_outcome(False, True, {})
('aborted', 'max_steps')
>>> episode_outcome(True, False, {"outcome": "aborted", "abort_reason": "collision"})
('aborted', 'collision')
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from dockrl.errors import EvaluationError

OUTCOMES = ("success", "false_positive", "aborted")


def episode_outcome(
    terminated: bool, truncated: bool, info: Mapping[str, Any]
) -> tuple[str, str | None]:
    """``(outcome, abort_reason)`` of an episode that ended with these flags and ``info``."""
    outcome = info.get("outcome")
    if outcome is None:
        outcome = "success" if terminated else "aborted"
    elif outcome not in OUTCOMES:
        msg = f"env: info.outcome: unknown outcome {outcome!r} (expected one of {OUTCOMES})"
        raise EvaluationError(msg)
    reason = info.get("abort_reason")
    if reason is None and outcome == "aborted" and truncated:
        reason = "max_steps"
    return str(outcome), reason

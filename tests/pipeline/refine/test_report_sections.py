"""The docking run's report sections: which revisions the before/after figures show."""

from __future__ import annotations

from dockrl.pipeline.refine.loop import RefineConfig, RefineResult
from dockrl.pipeline.refine.report_sections import _before_after, docking_sections


def _row(arm: str, iteration: int, policy: str) -> dict[str, object]:
    return {"arm": arm, "iteration": iteration, "policy": policy}


def test_before_after_is_the_base_and_each_arms_last_policy_once(tmp_path):
    rows = [
        _row("takeover", 0, "p0"), _row("random", 0, "p0"),
        _row("takeover", 1, "t1"), _row("random", 1, "r1"),
        _row("takeover", 2, "t2"), _row("random", 2, "t2"),  # random ended on t2's revision
    ]  # fmt: skip
    result = RefineResult(tmp_path, "done", "", rows, RefineConfig())
    picks = _before_after(result)
    assert [(label, row["policy"]) for label, row in picks] == [("base", "p0"), ("takeover", "t2")]
    no_change = RefineResult(tmp_path, "done", "", rows[:2], RefineConfig())
    assert [label for label, _ in _before_after(no_change)] == ["base"]


def test_the_docking_sections_are_takeover_coverage_and_fields():
    names = [hook.__name__ for hook in docking_sections()]
    assert names == ["takeover_section", "coverage_section", "fields_section"]

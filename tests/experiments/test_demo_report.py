"""Tests of dockrl.experiments.demo_report: the demo report rebuilt from stage outputs alone."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dockrl.errors import PipelineError
from dockrl.evaluation.report import Report, Section, Table, write_report
from dockrl.experiments.demo_report import comparison_section, refine_sections
from dockrl.pipeline.run.runner import StageOutcome

PNG = b"\x89PNG\r\n\x1a\n" + b"0" * 16  # only carried through as bytes


def _stages(out: Path) -> dict[str, StageOutcome]:
    by_name = {"discretized": StageOutcome("discretized", "discretize", "ran", "k", out / "d")}
    by_name["discretized"].revision = "ab" * 32
    for i, act in enumerate(("single", "gaussian")):
        pol, ev = out / f"policy-{act}", out / f"eval-{act}"
        pol.mkdir(parents=True)
        ev.mkdir()
        (pol / "fields.png").write_bytes(PNG)
        (ev / "fig8_episode_0.png").write_bytes(PNG)
        summary = {"episodes": 10, "success": 3 + i, "false_positive": 1, "aborted": 6 - i}
        (ev / "evaluation.json").write_text(json.dumps({**summary, "success_ci": [0.1, 0.6]}))
        by_name[f"policy-{act}"] = StageOutcome(f"policy-{act}", "train", "ran", "k", pol)
        by_name[f"eval-{act}"] = StageOutcome(f"eval-{act}", "evaluate", "ran", "k", ev)
    return by_name


def test_comparison_rows_beside_the_paper_and_figures_name_their_sources(tmp_path: Path) -> None:
    section = comparison_section(_stages(tmp_path), tmp_path)
    rows = section.tables[0].rows
    assert [(r["activation"], r["source"][:5]) for r in rows] == [
        ("single", "dockr"),
        ("single", "paper"),
        ("gaussian", "dockr"),
        ("gaussian", "paper"),
    ]
    assert rows[0]["success"] == 3 and rows[2]["success"] == 4 and rows[3]["success"] == 23
    assert rows[0]["policy"] == "policy-single" and rows[0]["dataset_revision"] == "ab" * 6
    assert [f.name for f in section.figures] == [
        "fields-single",
        "trajectory-single",
        "fields-gaussian",
        "trajectory-gaussian",
    ]
    assert all("abababababab" in f.caption for f in section.figures)


def test_missing_or_bad_stage_output_is_one_line_naming_the_file(tmp_path: Path) -> None:
    by_name = _stages(tmp_path)
    path = tmp_path / "eval-gaussian" / "evaluation.json"
    path.write_text("[]")
    with pytest.raises(PipelineError, match=r"eval-gaussian/evaluation\.json: top level: expected"):
        comparison_section(by_name, tmp_path)
    path.unlink()
    with pytest.raises(PipelineError, match=r"eval-gaussian/evaluation\.json: no such JSON file"):
        comparison_section(by_name, tmp_path)


def test_refine_sections_are_re_read_from_the_refine_report(tmp_path: Path) -> None:
    table = Table(["arm", "success"], [{"arm": "targeted", "success": 5}], title="rows")
    report = Report("refine", sections=[Section("Success", "text", [table])])
    write_report(report, tmp_path / "refine")
    sections = refine_sections(tmp_path / "refine")
    assert [s.heading for s in sections] == ["Refinement: Success"]
    assert sections[0].tables[0].rows == [{"arm": "targeted", "success": 5}]
    assert sections[0].tables[0].title == "rows"

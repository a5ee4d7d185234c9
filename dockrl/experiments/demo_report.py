"""The report of ``dockrl demo``: single vs Gaussian, then the refinement.

Built only from what the pipeline stages wrote (evaluation JSON, policy
directories, the refine report's JSON and PNGs), so it can be rebuilt from
the run directory alone.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from dockrl.errors import PipelineError
from dockrl.evaluation.report import (
    Figure,
    Link,
    Report,
    ReportPaths,
    Section,
    Table,
    write_report,
)
from dockrl.io.jsonio import read_json_object
from dockrl.pipeline.run.runner import StageOutcome

#: The paper's Table 3 (25 forward-docking test trials on the NAO).
PAPER_TABLE3 = {
    "single": {"success": 13, "aborted": 12, "episodes": 25, "mean_steps": 71.08, "std": 59.08},
    "gaussian": {"success": 23, "aborted": 2, "episodes": 25, "mean_steps": 13.70, "std": 11.19},
}

COLUMNS = (
    "activation",
    "source",
    "episodes",
    "success",
    "success_ci",
    "false_positive",
    "aborted",
    "mean_steps_success",
    "std_steps_success",
    "policy",
    "dataset_revision",
)

#: Headers of the comparison table: words with units.
LABELS = {
    "episodes": "test episodes",
    "success": "successes",
    "success_ci": "success (95 % CI)",
    "false_positive": "false positives",
    "mean_steps_success": "steps on success (mean)",
    "std_steps_success": "steps on success (std)",
    "dataset_revision": "dataset revision",
}


def _read_json(path: Path) -> dict[str, Any]:
    return read_json_object(path, PipelineError)


def _png(path: Path, name: str, caption: str) -> Figure | None:
    return Figure(name=name, caption=caption, png=path.read_bytes()) if path.exists() else None


def comparison_section(by_name: Mapping[str, StageOutcome], out: Path) -> Section:
    """Single vs Gaussian activation, measured, beside the paper's Table 3."""
    revision = by_name["discretized"].revision or "(not committed)"
    rows: list[dict[str, Any]] = []
    figures: list[Figure] = []
    for act in ("single", "gaussian"):
        ev = _read_json(by_name[f"eval-{act}"].output / "evaluation.json")
        policy = by_name[f"policy-{act}"].output
        rows.append(
            {
                "activation": act,
                "source": "dockrl (simulation)",
                "episodes": ev["episodes"],
                "success": ev["success"],
                "success_ci": ev.get("success_ci"),
                "false_positive": ev["false_positive"],
                "aborted": ev["aborted"],
                "mean_steps_success": ev.get("mean_steps_success"),
                "std_steps_success": ev.get("std_steps_success"),
                "policy": str(policy.relative_to(out)),
                "dataset_revision": revision[:12],
            }
        )
        paper = PAPER_TABLE3[act]
        rows.append(
            {
                "activation": act,
                "source": "paper Table 3 (NAO)",
                "episodes": paper["episodes"],
                "success": paper["success"],
                "false_positive": None,
                "aborted": paper["aborted"],
                "mean_steps_success": paper["mean_steps"],
                "std_steps_success": paper["std"],
            }
        )
        cap = f"policy {policy.relative_to(out)} trained on dataset revision {revision[:12]}"
        fig = _png(
            policy / "fields.png", f"fields-{act}", f"Receptive field (Fig. 7), {act}: {cap}."
        )
        if fig:
            figures.append(fig)
        for png in sorted(by_name[f"eval-{act}"].output.glob("fig8_episode_*.png"))[:1]:
            figures.append(
                Figure(
                    name=f"trajectory-{act}",
                    caption=f"Perceived vs true path (Fig. 8), {act}, {png.stem}: {cap}.",
                    png=png.read_bytes(),
                )
            )
    return Section(
        "Single vs Gaussian state activation",
        text="Both policies are trained by supervised SARSA on the same tele-operated "
        "demonstrations and tested from the same random starts (same seeds). "
        "The interval is a Wilson 95 % interval. The paper's rows are its NAO results.",
        tables=[Table(COLUMNS, rows, labels=LABELS)],
        figures=figures,
    )


def refine_sections(refine_dir: Path) -> list[Section]:
    """The refine report's sections, re-read from its JSON and PNG files."""
    data = _read_json(refine_dir / "report.json")
    sections = []
    for s in data.get("sections", []):
        figures = []
        for f in s.get("figures", []):
            fig = _png(refine_dir / f["path"], f"refine-{f['name']}", f["caption"])
            if fig:
                figures.append(fig)
        tables = [
            Table(
                t["columns"],
                t["rows"],
                t.get("title", ""),
                labels=dict(zip(t["columns"], t.get("headers") or t["columns"], strict=False)),
            )
            for t in s.get("tables", [])
        ]
        sections.append(Section(f"Refinement: {s['heading']}", s.get("text", ""), tables, figures))
    return sections


def write_demo_report(
    out: Path,
    by_name: Mapping[str, StageOutcome],
    *,
    settings: dict[str, Any],
    viewer: Path | None = None,
) -> ReportPaths:
    """Write ``out/report.{md,html,json}``; ``viewer`` is the final dataset's viewer page."""
    rec = by_name["recordings"].summary
    ing = by_name["ingested"].summary
    mean_steps = rec.get("mean_steps")
    steps = f"{mean_steps:.1f}" if isinstance(mean_steps, int | float) else "?"
    intro = (
        f"Simulated tele-operation recorded {rec.get('files')} forward-docking demonstrations "
        f"({steps} steps on average) as MCAP; ingest made a LeRobot v3.0 "
        f"dataset of {ing.get('episodes')} episodes / {ing.get('frames')} frames "
        f"(revision {(by_name['ingested'].revision or '')[:12]}), discretized with the "
        "paper's forward-docking state space (14 x 14 x 10 = 1960 cells, plus "
        "a 'marker not detected' state). "
        "The final dataset (after one refinement iteration) is in `dataset/`."
    )
    meta = {
        "settings": settings,
        "stages": {
            name: {
                "kind": o.kind,
                "status": o.status,
                "revision": (o.revision or "")[:12] or None,
                "output": str(o.output.relative_to(out)),
                "summary": o.summary,
            }
            for name, o in by_name.items()
        },
    }
    sections = [comparison_section(by_name, out), *refine_sections(by_name["refine"].output)]
    links = [Link("the final dataset (a plain LeRobot v3.0 root)", "dataset/")]
    if viewer is not None:
        href = os.path.relpath(viewer, out)
        links.insert(0, Link(f"look at its episodes: {href} (dockrl view dataset)", href))
    refine_html = by_name["refine"].output / "report.html"
    if refine_html.is_file():
        links.append(Link("the refinement report", os.path.relpath(refine_html, out)))
    report = Report(
        title="dockrl demo: forward docking",
        intro=intro,
        sections=sections,
        metadata=meta,
        links=links,
    )
    return write_report(report, out, stem="report")

"""The incremental retrain report of a refine run (Markdown, HTML, JSON).

One row per (arm, iteration): dataset revision, episodes, frames, state
coverage, success / false positive / aborted with Wilson 95% intervals and
mean steps on success; figures: success vs iteration for both arms, the
failure start positions (first and last iteration of each arm, with the
starts the loop requested), plus whatever the ``extra`` hooks add (the
simulator wiring adds the coverage map and receptive fields before/after).
Every figure's caption and PNG title name the dataset revision and policy.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

from dockrl.evaluation.plots.refine import ArmPoint, failure_starts, success_vs_iteration
from dockrl.evaluation.report import (
    Figure,
    Report,
    ReportPaths,
    Section,
    Table,
    rate_cell,
    write_report,
)
from dockrl.evaluation.rollouts import OUTCOMES
from dockrl.pipeline.refine.failure_regions import Workspace
from dockrl.pipeline.refine.loop import RefineResult

#: Columns of the iteration table (every row key also goes to the JSON).
COLUMNS = (
    "arm",
    "iteration",
    "revision",
    "demos_added",
    "episodes",
    "frames",
    "coverage",
    "success_shown",
    "false_positive_shown",
    "aborted_shown",
    "mean_steps",
)

#: Headers of the iteration table: words with units.
LABELS = {
    "revision": "dataset revision",
    "demos_added": "demos added",
    "coverage": "cells visited (share)",
    "success_shown": "success of test episodes (95 % CI)",
    "false_positive_shown": "false positives (95 % CI)",
    "aborted_shown": "aborted (95 % CI)",
    "mean_steps": "steps on success (mean)",
}


def _shown(row: dict[str, Any]) -> dict[str, Any]:
    """A row with the three outcome cells ``k/n (lo–hi %)`` added."""
    out = dict(row)
    for key in OUTCOMES:
        out[f"{key}_shown"] = rate_cell(row.get(key), row.get("n_eval"), row.get(f"{key}_ci"))
    return out


#: A hook adding report sections (e.g. coverage map, receptive fields).
SectionHook = Callable[[RefineResult], Sequence[Section]]


def _arm_points(result: RefineResult, arm: str) -> list[ArmPoint]:
    return [
        ArmPoint(
            iteration=r["iteration"],
            rate=r["success_rate"],
            low=r["success_ci"][0],
            high=r["success_ci"][1],
            demos=r["demos_added"],
        )
        for r in result.arm_rows(arm)
    ]


def _arms(result: RefineResult) -> list[str]:
    return list(dict.fromkeys(r["arm"] for r in result.rows))


def success_figure(result: RefineResult) -> Figure:
    """Success vs iteration, both arms; the title names the last revisions and policies."""
    arms = _arms(result)
    last = {a: result.arm_rows(a)[-1] for a in arms}
    base = result.rows[0]["revision"]
    desc = "; ".join(f"{a}: {r['revision']} / {r['policy']}" for a, r in last.items())
    caption = f"Success rate vs iteration from {base}. Last revision / policy per arm — {desc}"
    fig = success_vs_iteration(
        {a: _arm_points(result, a) for a in arms},
        title=f"success vs iteration (from {base})\n{desc}",
        target=result.config.target_success,
    )
    return Figure.from_matplotlib(fig, "success-vs-iteration", caption)


def failure_figures(result: RefineResult, workspace: Workspace) -> list[Figure]:
    """Evaluation start poses by outcome (+ requested demos) at the first and last iteration."""
    out = []
    cells = result.config.cells[: workspace.ndim]
    for arm in _arms(result):
        rows = result.arm_rows(arm)
        picks = [rows[0], rows[-1]] if len(rows) > 1 else rows[:1]
        for row in picks:
            k = row["iteration"]
            ev = result.outcomes(arm, k)
            if ev.starts.shape[1] < 2:
                continue
            where = f"policy {row['policy']} trained on {row['revision']}"
            caption = (
                f"{arm}, iteration {k}: evaluation start poses by outcome "
                f"(eval seed {row.get('eval_seed')}); {where}"
            )
            fig = failure_starts(
                ev.starts,
                list(ev.outcomes),
                names=workspace.names,
                bounds=(workspace.low, workspace.high),
                cells=cells,
                requested=result.requested(arm, k),
                title=f"{arm} iteration {k} starts\n{where}",
            )
            out.append(Figure.from_matplotlib(fig, f"failures-{arm}-iteration-{k}", caption))
    return out


def _intro(result: RefineResult, meta: dict[str, Any]) -> str:
    cfg = result.config
    arms = _arms(result)
    lines = [
        f"Status: {result.status}. Stopped because: {result.stop_reason or 'not yet'}.",
        f"Target success {cfg.target_success:g}; up to {cfg.iterations} iterations of "
        f"{cfg.demos_per_iteration} demonstrations"
        + (f" (at most {cfg.max_demos} in all)" if cfg.max_demos is not None else "")
        + f"; {cfg.eval_episodes} evaluation episodes per iteration; seed {cfg.seed}.",
    ]
    if len(arms) > 1:
        lines.append(
            "The targeted arm asks for demonstrations where the policy failed (densest cells "
            "of a coarse grid of failed start poses); the control arm adds the same number "
            "from uniformly random starts. Both start from the same revision and are "
            "evaluated on the same start poses at each iteration."
        )
    if meta.get("dataset"):
        lines.append(f"Base dataset: {meta['dataset']}.")
    return "\n\n".join(lines)


def build_refine_report(
    result: RefineResult,
    workspace: Workspace,
    *,
    title: str = "Incremental refinement",
    metadata: dict[str, Any] | None = None,
    extra: Sequence[SectionHook] = (),
) -> Report:
    """The report of a refine run (see the module docstring)."""
    meta = dict(metadata or {})
    rows = [_shown(r) for r in result.rows]
    sections = [
        Section(
            "Iterations",
            text="One row per arm and iteration; intervals are Wilson 95 % intervals; "
            "steps are the mean over successful test episodes.",
            tables=[Table(COLUMNS, rows, labels=LABELS)],
        ),
        Section("Success vs iteration", figures=[success_figure(result)]),
        Section(
            "Failure start positions",
            text="Start poses of the evaluation episodes by outcome on the coarse failure "
            "grid; diamonds are the starts requested for the next iteration.",
            figures=failure_figures(result, workspace),
        ),
    ]
    for hook in extra:
        sections.extend(hook(result))
    meta.update(
        {
            "status": result.status,
            "stop_reason": result.stop_reason,
            "config": result.config.to_dict(),
            "workspace": workspace.to_dict(),
        }
    )
    if result.request_file is not None:
        # relative to the report (it is written into the run directory)
        meta["request_file"] = os.path.relpath(result.request_file, result.out_dir)
    final = {a: result.arm_rows(a)[-1] for a in _arms(result)}
    meta["final"] = {
        a: {"revision": r["revision"], "success_rate": r["success_rate"]} for a, r in final.items()
    }
    return Report(title=title, intro=_intro(result, meta), sections=sections, metadata=meta)


def write_refine_report(
    result: RefineResult,
    workspace: Workspace,
    *,
    title: str = "Incremental refinement",
    metadata: dict[str, Any] | None = None,
    extra: Sequence[SectionHook] = (),
) -> ReportPaths:
    """Build the report and write ``report.{md,html,json}`` into the run directory."""
    report = build_refine_report(result, workspace, title=title, metadata=metadata, extra=extra)
    return write_report(report, result.out_dir, stem="report")

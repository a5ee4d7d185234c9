"""The incremental retrain report of a refine run (Markdown, HTML, JSON).

One row per (arm, iteration): dataset revision, episodes, frames, state
coverage, success / false positive / aborted with Wilson 95% intervals,
mean steps on success and the paired difference to the control arm on the
same held-out starts; a summary per arm (final success, demonstrations to
the target); figures: the arms' success curves with intervals against the
demonstrations added, the take-over poses on the workspace, the failure
start positions (first and last iteration of each arm, with the starts the
loop requested), plus whatever the ``extra`` hooks add (the simulator
wiring adds the coverage maps and receptive fields before/after).
Every figure's caption and PNG title name the dataset revision and policy.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

from dockrl.evaluation.envs.outcome import OUTCOMES
from dockrl.evaluation.plots.refine import ArmPoint, failure_starts, pose_map, success_vs_demos
from dockrl.evaluation.report import (
    Figure,
    Report,
    ReportPaths,
    Section,
    Table,
    rate_cell,
    write_report,
)
from dockrl.pipeline.refine.failure_regions import Workspace
from dockrl.pipeline.refine.loop import RefineResult

#: Columns of the iteration table (all row keys also go to the JSON).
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
    "diff_shown",
)

#: Headers of the iteration table: words with units.
LABELS = {
    "revision": "dataset revision",
    "demos_added": "demos added",
    "coverage": "cells visited (share)",
    "success_shown": "success on the held-out starts (95 % CI)",
    "false_positive_shown": "false positives (95 % CI)",
    "aborted_shown": "aborted (95 % CI)",
    "mean_steps": "steps on success (mean)",
    "diff_shown": "success minus control arm's, same starts (95 % CI)",
}


def _diff_cell(diff: float | None, ci: Sequence[float] | None) -> str:
    """``+0.125 (+0.076 to +0.180)``; empty for the control arm itself."""
    if diff is None or ci is None:
        return ""
    return f"{diff:+.3f} ({ci[0]:+.3f} to {ci[1]:+.3f})"


def _shown(row: dict[str, Any]) -> dict[str, Any]:
    """A row with the outcome cells ``k/n (lo–hi %)`` and the paired difference added."""
    out = dict(row)
    for key in OUTCOMES:
        out[f"{key}_shown"] = rate_cell(row.get(key), row.get("n_eval"), row.get(f"{key}_ci"))
    out["diff_shown"] = _diff_cell(row.get("diff_vs_control"), row.get("diff_ci"))
    return out


#: Columns of the per-arm summary (every key also goes to the JSON).
SUMMARY_COLUMNS = (
    "arm",
    "demos_added",
    "final_success_shown",
    "demos_to_target",
    "final_diff_shown",
)

SUMMARY_LABELS = {
    "demos_added": "demos added",
    "final_success_shown": "success after the last iteration (95 % CI)",
    "demos_to_target": "demos added to reach the target",
    "final_diff_shown": "final success minus control arm's (95 % CI)",
}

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
    return result.arms


def arm_summary(result: RefineResult) -> list[dict[str, Any]]:
    """Per arm: iterations, demonstrations added, final success, demos to the target."""
    out = []
    for arm in _arms(result):
        last = result.arm_rows(arm)[-1]
        out.append(
            {
                "arm": arm,
                "iterations": last["iteration"],
                "demos_added": last["demos_added"],
                "final_success": last["success_rate"],
                "final_success_ci": last["success_ci"],
                "demos_to_target": result.demos_to_target(arm),
                "final_diff_vs_control": last.get("diff_vs_control"),
                "final_diff_ci": last.get("diff_ci"),
                "final_success_shown": rate_cell(
                    last.get("success"), last.get("n_eval"), last.get("success_ci")
                ),
                "final_diff_shown": _diff_cell(last.get("diff_vs_control"), last.get("diff_ci")),
            }
        )
    return out


def success_figure(result: RefineResult) -> Figure:
    """Success vs demonstrations added, every arm; the title names the last revisions."""
    arms = _arms(result)
    last = {a: result.arm_rows(a)[-1] for a in arms}
    base = result.rows[0]["revision"]
    desc = "; ".join(f"{a}: {r['revision']} / {r['policy']}" for a, r in last.items())
    n = result.rows[0]["n_eval"]
    caption = (
        f"Success rate on the same {n} held-out starts vs demonstrations added, from {base}. "
        f"Last revision / policy per arm — {desc}"
    )
    fig = success_vs_demos(
        {a: _arm_points(result, a) for a in arms},
        title=f"success vs demonstrations added (from {base}, {n} held-out starts)\n{desc}",
        target=result.config.target_success,
    )
    return Figure.from_matplotlib(fig, "success-vs-demos", caption)


def takeover_figure(
    result: RefineResult, landmarks: Sequence[Sequence[float]] = ()
) -> Figure | None:
    """The take-over poses of every iteration (arrows: heading), over the held-out starts."""
    groups = {}
    for arm in _arms(result):
        for row in result.arm_rows(arm):
            reqs = [r for r in result.requests(arm, row["iteration"]) if r.strategy == "takeover"]
            if reqs and len(reqs[0].pose) >= 2:
                groups[f"after iteration {row['iteration']}"] = [list(r.pose[:3]) for r in reqs]
    if not groups:
        return None
    import numpy as np

    ev = result.outcomes(_arms(result)[0], 0)
    bg = ev.poses if ev.poses is not None and ev.poses.shape[1] >= 2 else None
    last = result.arm_rows("takeover")[-1]
    fig = pose_map(
        {k: np.asarray(v, dtype=np.float64) for k, v in groups.items()},
        title=f"take-over poses (last: {last['revision']} / {last['policy']})",
        landmarks=landmarks,
        background=bg,
    )
    caption = (
        "Where the operator took over: the pose at the first unlearnt state of a failed "
        f"episode, else {result.config.takeover_back} steps before its end (arrows: heading); "
        f"grey: the held-out evaluation starts. Last revision {last['revision']}."
    )
    return Figure.from_matplotlib(fig, "takeover-poses", caption)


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
        + f"; the same {cfg.eval_episodes} held-out evaluation starts and seed for every "
        f"arm and iteration (common random numbers); seed {cfg.seed}.",
    ]
    what = {
        "takeover": "takeover: the operator takes over failed episodes where the policy went "
        "wrong (its first state with all action values equal, else "
        f"{cfg.takeover_back} steps before the failure) and demonstrates from that pose",
        "failed-starts": "failed-starts: new starts in the densest cells of a coarse grid "
        "of the failed episodes' start poses",
        "random": "random: starts drawn uniformly over the start region (the control arm)",
    }
    lines.append(
        "Arms (all start from the same revision and add the same number of demonstrations "
        "per iteration): " + "; ".join(what[a] for a in arms if a in what) + "."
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
            "Arms",
            text=f"Per arm: success after the last iteration (Wilson 95%), demonstrations "
            f"added when it first reached {result.config.target_success:g} on the held-out "
            "starts (None: never), and the final paired difference to the control arm "
            "(Newcombe 95% interval).",
            tables=[Table(SUMMARY_COLUMNS, arm_summary(result), labels=SUMMARY_LABELS)],
        ),
        Section(
            "Iterations",
            text="One row per arm and iteration; intervals are Wilson 95 % intervals; "
            "steps are the mean over successful test episodes; the difference to the "
            "control arm is on the same held-out starts, with Newcombe's 95 % interval "
            "for paired proportions.",
            tables=[Table(COLUMNS, rows, labels=LABELS)],
        ),
        Section("Success vs demonstrations added", figures=[success_figure(result)]),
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
    meta["arms"] = arm_summary(result)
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

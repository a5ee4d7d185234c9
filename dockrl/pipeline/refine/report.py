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

from collections.abc import Callable, Sequence
from typing import Any

from dockrl.evaluation.plots.refine import ArmPoint, failure_starts, pose_map, success_vs_demos
from dockrl.evaluation.report import Figure, Report, ReportPaths, Section, Table, write_report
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
    "n_eval",
    "success",
    "success_ci",
    "false_positive",
    "false_positive_ci",
    "aborted",
    "aborted_ci",
    "mean_steps",
    "diff_vs_control",
    "diff_ci",
)

#: Columns of the per-arm summary.
SUMMARY_COLUMNS = ("arm", "iterations", "demos_added", "final_success", "final_success_ci",
                   "demos_to_target", "final_diff_vs_control", "final_diff_ci")  # fmt: skip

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
    rows = [dict(r) for r in result.rows]
    sections = [
        Section(
            "Arms",
            text=f"Per arm: success after the last iteration (Wilson 95%), demonstrations "
            f"added when it first reached {result.config.target_success:g} on the held-out "
            "starts (None: never), and the final paired difference to the control arm "
            "(Newcombe 95% interval).",
            tables=[Table(SUMMARY_COLUMNS, arm_summary(result))],
        ),
        Section(
            "Iterations",
            text="One row per arm and iteration; *_ci are Wilson 95% intervals; "
            "mean_steps is over successful episodes; diff_vs_control is the success "
            "difference to the control arm on the same starts (diff_ci: Newcombe's 95% "
            "interval for paired proportions).",
            tables=[Table(COLUMNS, rows)],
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
        meta["request_file"] = str(result.request_file)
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

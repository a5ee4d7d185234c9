"""The docking run's own sections of the refine report.

:func:`docking_sections` are the ``extra`` hooks of
:func:`~dockrl.pipeline.refine.report.write_refine_report` for a run on the
docking simulator: the take-over poses on the workspace with the markers,
the state coverage and the receptive fields (Fig. 7) of the base dataset and
policy and of each arm's last revision.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from dockrl.evaluation.report import Figure, Section
from dockrl.pipeline.refine.loop import RefineResult


def _before_after(result: RefineResult) -> list[tuple[str, dict[str, Any]]]:
    """(label, row) of the base and the last iteration of each arm, without repeats."""
    arms = result.arms
    picks = [("base", result.arm_rows(arms[0])[0])]
    picks += [(a, result.arm_rows(a)[-1]) for a in arms]
    out, seen = [], set()
    for label, row in picks:
        if row["policy"] not in seen:
            seen.add(row["policy"])
            out.append((label, row))
    return out


def coverage_section(result: RefineResult) -> list[Section]:
    """Coverage maps of the base dataset and of each arm's last revision."""
    from dockrl.evaluation.plots.coverage import coverage_counts, coverage_figure
    from dockrl.pipeline.stages.coverage import dataset_state_indices

    figures = []
    for label, row in _before_after(result):
        index, disc = dataset_state_indices(result.path(row["dataset"]))
        when = "base" if row["iteration"] == 0 else f"{label} iteration {row['iteration']}"
        fig = coverage_figure(
            coverage_counts(index, disc), disc, title=f"{row['revision']} ({when})"
        )
        caption = (
            f"State coverage of dataset {row['revision']} ({when}): "
            f"{row['coverage']:.1%} of the states visited"
        )
        figures.append(Figure.from_matplotlib(fig, f"coverage-{label}", caption, dpi=72))
    return [Section("State coverage before and after", figures=figures)]


def fields_section(result: RefineResult) -> list[Section]:
    """Receptive fields (Fig. 7) before (base) and after (last of each arm) of one action unit.

    The unit is the base policy's most excited one (largest sum of positive
    weights: the most demonstrated action, ``F`` for forward docking), the
    same in every figure.
    """
    from dockrl.evaluation.plots.receptive_field import plot_receptive_fields
    from dockrl.training.policy import Policy

    figures = []
    picks = _before_after(result)
    base_w = np.asarray(Policy.load(result.path(picks[0][1]["policy"])).weights)
    action = int(np.argmax(np.clip(base_w.reshape(base_w.shape[0], -1), 0, None).sum(axis=1)))
    for label, row in picks:
        policy = Policy.load(result.path(row["policy"]))
        disc = policy.discretizer
        names = list(policy.action_names)
        when = "before" if row["iteration"] == 0 else f"after, {label} iteration {row['iteration']}"
        where = f"policy {row['policy']} trained on {row['revision']}"
        fig = plot_receptive_fields(
            policy.weights,
            disc.shape,
            action,
            names=disc.names,
            action_name=names[action],
            absent_bin=disc.absent_bin,
            title=f"receptive field of {names[action]} ({when})\n{where}",
        )
        caption = f"Receptive field of action {names[action]} ({when}): {where}"
        figures.append(Figure.from_matplotlib(fig, f"receptive-field-{label}", caption))
    return [Section("Receptive fields before and after", figures=figures)]


def takeover_section(result: RefineResult) -> list[Section]:
    """The take-over poses of every iteration on the workspace (top view, with the markers)."""
    from dockrl.evaluation.tasks.registry import get_task
    from dockrl.pipeline.refine.report import takeover_figure

    fig = takeover_figure(result, get_task("dock-forward").landmarks)
    return [] if fig is None else [Section("Take-over poses", figures=[fig])]


def docking_sections() -> list[Callable[[RefineResult], Sequence[Section]]]:
    """Coverage map and receptive-field sections for the refine report."""
    return [takeover_section, coverage_section, fields_section]

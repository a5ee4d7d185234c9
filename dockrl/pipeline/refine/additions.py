"""The datasets of a refine run: demonstrations added to the base, and their summaries.

- :func:`add_demonstrations` appends the episodes of one dataset to another
  (same features) into a new dataset (the one merge,
  :func:`dockrl.datasets.lerobot.merge.merge_datasets`), with the refine
  provenance of each added episode in its sidecar.
- :func:`summarize_dataset` gives episodes, frames and state coverage.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

from dockrl.datasets.lerobot.sidecar import REFINE, Sidecar
from dockrl.errors import DatasetError, DockrlError, PipelineError
from dockrl.pipeline.refine.outcomes import DatasetSummary


def add_demonstrations(
    base: Path | str,
    addition: Path | str,
    out: Path | str,
    provenance: dict[str, dict[str, Any]] | None = None,
) -> Path:
    """A new dataset at ``out``: the episodes of ``base`` then those of ``addition``.

    :func:`dockrl.datasets.lerobot.merge.merge_datasets` of the two (its
    compatibility check: the addition was ingested and discretized like the
    base; its errors as :class:`~dockrl.errors.PipelineError`), the addition's
    episodes with ``origin = "refine"`` and, in their provenance's ``extra``,
    ``refine`` = ``provenance[<recording file name>]`` (the refine loop's:
    strategy, arm, iteration, request, and for take-over the evaluation
    episode, step, reason, pose, perceived state), or ``{}`` when it has none.
    A recording the loop wrote itself (``provenance[...]["recording"]``) is
    stored as ``source_file`` relative to the refine output directory, which
    may have been renamed since it was written.
    """
    from dockrl.datasets.lerobot.merge import merge_datasets
    from dockrl.datasets.lerobot.reader import DatasetReader

    n_base = DatasetReader(base).num_episodes

    def annotate(side: Sidecar) -> Sidecar:
        return _with_refine_provenance(side, n_base, provenance or {})

    # video segments reused as encoded, statistics exact (dockrl.datasets.lerobot.merge)
    try:
        merge_datasets([base, addition], out, origins=[None, REFINE], annotate=annotate)
    except DatasetError as err:
        raise PipelineError(str(err)) from err
    return Path(out)


def _with_refine_provenance(
    side: Sidecar, n_base: int, provenance: dict[str, dict[str, Any]]
) -> Sidecar:
    """``side`` with the refine provenance of every added episode (``extra["refine"]``)."""
    episodes = dict(side.episodes)
    for i, prov in side.episodes.items():
        if i < n_base:
            continue
        refine = provenance.get(Path(prov.source_file or "").name, {})
        # a recording the loop wrote itself: relative to the refine output directory
        source = refine.get("recording", prov.source_file)
        episodes[i] = replace(prov, source_file=source, extra={**prov.extra, "refine": refine})
    return replace(side, episodes=episodes)


def summarize_dataset(dataset: Path | str) -> DatasetSummary:
    """Episodes, frames and the fraction of discrete states visited (discretized datasets)."""
    from dockrl.datasets.lerobot.reader import DatasetReader
    from dockrl.evaluation.visits import coverage_counts, coverage_summary
    from dockrl.pipeline.stages.coverage import dataset_state_indices

    reader = DatasetReader(dataset)
    try:
        index, disc = dataset_state_indices(dataset)
        coverage = float(coverage_summary(coverage_counts(index, disc), disc)["fraction_visited"])
    except DockrlError:
        coverage = math.nan
    return DatasetSummary(reader.num_episodes, reader.num_frames, coverage)

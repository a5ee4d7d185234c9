"""The ``coverage`` stage: which discrete states a dataset's frames visit.

Writes ``coverage.json`` (cells visited, fraction of the state space — the
paper quotes 15.2% for the grid world, ~5% backward, ~1% forward docking —,
frames, per-variable histograms, per-pair projection fractions) and
``coverage.png`` (:func:`dockrl.evaluation.plots.coverage.coverage_figure`)
into an output directory. A discretized dataset supplies its own
``observation.state_index`` and spec (its sidecar); any other
dataset needs a spec to bin ``observation.state`` with.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.tables import column_to_numpy
from dockrl.datasets.spec.discretizer import Discretizer, SpecBundle, load_spec
from dockrl.evaluation.visits import coverage_counts, coverage_summary
from dockrl.io.outputs import refuse_existing
from dockrl.pipeline.stages.binding import bind_spec, require_discretized, states_of

COVERAGE_JSON = "coverage.json"
COVERAGE_PNG = "coverage.png"


@dataclass(frozen=True)
class CoverageReport:
    """Where the report went and its figures (the ``coverage.json`` content)."""

    output: Path  # ``out_dir``
    json_path: Path
    png_path: Path
    summary: dict[str, Any]


def write_coverage_report(
    counts: NDArray[np.int64],
    discretizer: Discretizer,
    out_dir: str | Path,
    *,
    title: str | None = None,
    extra: dict[str, Any] | None = None,
    overwrite: bool = False,
) -> CoverageReport:
    """Write ``coverage.json`` and ``coverage.png`` for visit ``counts`` into ``out_dir``
    (refused if it is not empty, unless ``overwrite``)."""
    out = refuse_existing(out_dir, overwrite)
    out.mkdir(parents=True, exist_ok=True)
    summary = coverage_summary(counts, discretizer)
    if extra:
        summary.update(extra)
    json_path = out / COVERAGE_JSON
    json_path.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    from dockrl.evaluation.plots.coverage import save_coverage_png  # matplotlib on use only

    png_path = save_coverage_png(counts, discretizer, out / COVERAGE_PNG, title=title)
    return CoverageReport(out, json_path, png_path, summary)


def dataset_state_indices(
    dataset: str | Path, spec: str | Path | SpecBundle | None = None
) -> tuple[NDArray[np.int64], Discretizer]:
    """Flat state index of every frame and the discretizer that produced it.

    Without ``spec`` the dataset must be discretized (its stored spec and
    ``observation.state_index`` are used); with one, ``observation.state``
    (the spec's features and components) is binned afresh.
    """
    reader = DatasetReader(dataset)
    if spec is None:
        stored = require_discretized(reader, ("observation.state_index",), "or pass a spec")
        disc = stored.discretizer
        table = reader.table(["observation.state_index"])
        feat = reader.info.features["observation.state_index"]
        col = column_to_numpy(table.column("observation.state_index"), feat, str(reader.root))
        return np.asarray(col, dtype=np.int64).reshape(-1), disc
    bundle = spec if isinstance(spec, SpecBundle) else load_spec(spec)
    binding = bind_spec(bundle, reader)
    parts = []
    for ep in reader.iter_episodes(decode_video=False):
        states = states_of(ep.frames, binding)
        keep = bundle.discretizer.keep_mask(states)
        parts.append(bundle.discretizer.transform(states[keep])[1])
    index = np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)
    return index.astype(np.int64), bundle.discretizer


def coverage_report(
    dataset: str | Path,
    out_dir: str | Path,
    spec: str | Path | SpecBundle | None = None,
    *,
    overwrite: bool = False,
) -> CoverageReport:
    """The ``dockrl coverage`` stage: report of ``dataset`` into ``out_dir`` (a non-empty
    ``out_dir`` is refused before any work unless ``overwrite``)."""
    refuse_existing(
        out_dir, overwrite, inputs=[dataset, *([spec] if isinstance(spec, str | Path) else [])]
    )
    index, disc = dataset_state_indices(dataset, spec)
    counts = coverage_counts(index, disc)
    return write_coverage_report(
        counts,
        disc,
        out_dir,
        title=Path(dataset).name,
        extra={"dataset": str(dataset)},
        overwrite=overwrite,
    )

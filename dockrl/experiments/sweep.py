"""``dockrl sweep SWEEP.toml``: a grid of experiments on the local pool or Ray.

A sweep file names an experiment kind (:mod:`dockrl.experiments.sweep_cells`),
its fixed parameters, the grid and the seeds::

    [sweep]
    experiment = "docking"        # or "refine"
    out = "sweep-sigma"           # relative to this file
    seeds = [0, 1, 2, 3, 4]
    executor = "local"            # or "ray" (+ address = "ray://head:10001")
    workers = 2

    [params]                      # fixed for every cell
    env = "dock-forward"
    episodes = 200

    [grid]                        # every combination is a cell, once per seed
    sigma = [0.0, 0.5, 0.85, 1.5, 2.5]
    activation = ["single", "gaussian"]

Each cell runs with its own seed (the replicate's, so cells that differ
only in a swept parameter share demonstrations and test starts: common
random numbers along every axis). A cell's metrics depend only on
``(experiment, params, seed)``, so the table is the same whatever the
executor or worker count. Finished cells are cached in
``OUT/cells/<key>.json`` (key = hash of kind, parameters, seed and
dockrl's source code), so an interrupted sweep resumes where it stopped and a
re-run costs nothing. Outputs: ``OUT/results.json`` and ``OUT/results.csv``
(one row per cell), ``OUT/summary.json`` (mean and 95% t interval over
seeds per grid point) and ``OUT/plot-<param>.png`` per swept parameter.
"""

from __future__ import annotations

import csv
import functools
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dockrl import __version__
from dockrl.errors import ConfigError
from dockrl.evaluation.metrics import mean_interval
from dockrl.executors import EXECUTORS, Executor, using_executor
from dockrl.experiments.sweep_cells import CELL_KINDS, Cell, run_cell
from dockrl.io.atomic import atomic_file, write_text_atomic
from dockrl.io.jsonio import read_json_or_none
from dockrl.io.table import check_keys
from dockrl.io.tomlio import read_toml_file
from dockrl.progress import Progress, Tally, say

_SWEEP_KEYS = {"experiment", "out", "seeds", "executor", "address", "workers", "metrics"}


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file."""

    experiment: str
    out: Path
    seeds: tuple[int, ...]
    params: dict[str, Any]
    grid: dict[str, list[Any]]
    executor: str = "local"
    address: str | None = None
    workers: int = 1
    #: metrics plotted (default: every numeric metric of the first cell)
    metrics: tuple[str, ...] = ()
    source: Path | None = None

    def cells(self) -> list[Cell]:
        """Every (grid point, seed) as a :class:`Cell`, grid order then seed."""
        keys = list(self.grid)
        out = []
        for values in itertools.product(*(self.grid[k] for k in keys)):
            point = dict(zip(keys, values, strict=True))
            for seed in self.seeds:
                out.append(Cell(self.experiment, {**self.params, **point}, int(seed)))
        return out


def _fail(path: Path, where: str, what: str) -> ConfigError:
    return ConfigError(f"{path}: {where}: {what}")


def parse_sweep(data: dict[str, Any], path: Path) -> SweepSpec:
    """A :class:`SweepSpec` from the TOML tables; ConfigError names the file and key."""
    check_keys(data, ("sweep", "params", "grid"), str(path), "", ConfigError, what="table")
    sw = data.get("sweep")
    if not isinstance(sw, dict):
        raise _fail(path, "sweep", "missing table [sweep]")
    check_keys(sw, _SWEEP_KEYS, str(path), "sweep", ConfigError)
    kind = sw.get("experiment")
    if kind not in CELL_KINDS:
        raise _fail(path, "sweep.experiment", f"{kind!r}: expected one of {sorted(CELL_KINDS)}")
    seeds = sw.get("seeds", [0])
    if not isinstance(seeds, list) or not seeds or not all(type(s) is int for s in seeds):
        raise _fail(path, "sweep.seeds", f"expected a non-empty list of integers, got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise _fail(path, "sweep.seeds", f"{seeds}: a seed is listed twice")
    executor = sw.get("executor", "local")
    if executor not in EXECUTORS:
        raise _fail(path, "sweep.executor", f"{executor!r}: expected one of {sorted(EXECUTORS)}")
    workers = sw.get("workers", 1)
    if type(workers) is not int or workers < 1:
        raise _fail(path, "sweep.workers", f"expected an integer >= 1, got {workers!r}")
    out = sw.get("out")
    if not isinstance(out, str) or not out:
        raise _fail(path, "sweep.out", "expected the output directory (relative to the file)")
    params = data.get("params", {})
    grid = data.get("grid", {})
    if not isinstance(params, dict) or not isinstance(grid, dict):
        raise _fail(path, "params/grid", "expected tables")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise _fail(path, f"grid.{key}", f"expected a non-empty list, got {values!r}")
        if key in params:
            raise _fail(path, f"grid.{key}", "also given in [params]")
    metrics = sw.get("metrics", [])
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        raise _fail(path, "sweep.metrics", f"expected a list of metric names, got {metrics!r}")
    return SweepSpec(
        experiment=str(kind),
        out=(path.parent / out).resolve(),
        seeds=tuple(seeds),
        params=dict(params),
        grid={k: list(v) for k, v in grid.items()},
        executor=str(executor),
        address=sw.get("address"),
        workers=workers,
        metrics=tuple(metrics),
        source=path,
    )


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and parse a sweep file."""
    p = Path(path)
    data = read_toml_file(p, "sweep", ConfigError)
    return parse_sweep(data, p)


@functools.cache
def code_fingerprint() -> str:
    """A hash of dockrl's own source files: a changed simulator or trainer reruns the cells."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256(__version__.encode())
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def cell_key(cell: Cell) -> str:
    """The cache key of a cell: kind, parameters, seed and the code (:func:`code_fingerprint`).

    >>> cell_key(Cell("docking", {"sigma": 1.0}, 3)) == cell_key(Cell("docking", {"sigma": 1.0}, 3))
    True
    """
    text = json.dumps(
        {"kind": cell.kind, "params": cell.params, "seed": cell.seed, "code": code_fingerprint()},
        sort_keys=True,
    )
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


@dataclass
class SweepResult:
    """Rows (one per cell: swept parameters, seed, metrics) and where they were written."""

    spec: SweepSpec
    rows: list[dict[str, Any]]
    ran: int
    cached: int
    files: dict[str, Path] = field(default_factory=dict)


def _cached(path: Path) -> dict[str, Any] | None:
    data = read_json_or_none(path)  # absent, or a damaged leftover: run the cell again
    metrics = data.get("metrics") if isinstance(data, dict) else None
    return metrics if isinstance(metrics, dict) else None


def run_sweep(
    spec: SweepSpec,
    *,
    executor: str | Executor | None = None,
    workers: int | None = None,
    address: str | None = None,
    progress: Progress | None = None,
) -> SweepResult:
    """Run every cell not yet cached, then write the tables and plots.

    ``executor`` / ``workers`` / ``address`` override the file's. ``progress``
    gets a ``("sweep", "cells")`` event as each cell finishes (cached cells
    count as done from the start).
    """
    cells = spec.cells()
    cache = spec.out / "cells"
    metrics: dict[int, dict[str, Any]] = {}
    todo = []
    for i, cell in enumerate(cells):
        hit = _cached(cache / f"{cell_key(cell)}.json")
        if hit is None:
            todo.append(i)
        else:
            metrics[i] = hit
    say(
        progress,
        "sweep",
        f"{len(cells)} cells: {len(cells) - len(todo)} cached, {len(todo)} to run",
    )
    tally = Tally(progress, "sweep", "cells", total=len(cells))
    tally.advance(len(metrics))

    def done(j: int, result: dict[str, Any]) -> None:
        i = todo[j]
        cell = cells[i]
        metrics[i] = result
        record = {"kind": cell.kind, "params": cell.params, "seed": cell.seed, "metrics": result}
        write_text_atomic(cache / f"{cell_key(cell)}.json", json.dumps(record, indent=2) + "\n")
        tally.advance(message=f"cell {len(metrics)}/{len(cells)} done: {_label(spec, cell)}")

    with using_executor(
        executor if executor is not None else spec.executor,
        workers=workers or spec.workers,
        address=address if address is not None else spec.address,
    ) as ex:
        ex.map(run_cell, [cells[i] for i in todo], on_result=done)
    rows = [
        {**{k: c.params[k] for k in spec.grid}, "seed": c.seed, **metrics[i]}
        for i, c in enumerate(cells)
    ]
    result = SweepResult(spec, rows, ran=len(todo), cached=len(cells) - len(todo))
    result.files = write_outputs(result)
    return result


def _label(spec: SweepSpec, cell: Cell) -> str:
    point = ", ".join(f"{k}={cell.params[k]}" for k in spec.grid)
    return f"{point}{', ' if point else ''}seed={cell.seed}"


def _numeric(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def metric_names(spec: SweepSpec, rows: list[dict[str, Any]]) -> list[str]:
    """The metrics to summarise: the file's, else every numeric one of the rows."""
    if spec.metrics:
        return list(spec.metrics)
    skip = {*spec.grid, "seed"}
    names: dict[str, None] = {}
    for row in rows:
        for k, v in row.items():
            if k not in skip and _numeric(v):
                names[k] = None
    return list(names)


def summarize(spec: SweepSpec, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per grid point: mean and 95% t interval over seeds of every metric.

    A metric missing or null in a seed (e.g. never reached a target) is
    left out of that point's mean and counted in ``<metric>.n``.
    """
    points: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        key = json.dumps([row[k] for k in spec.grid])
        points.setdefault(key, []).append(row)
    out = []
    for group in points.values():
        entry: dict[str, Any] = {k: group[0][k] for k in spec.grid}
        entry["seeds"] = len(group)
        for m in metric_names(spec, rows):
            vals = [float(r[m]) for r in group if _numeric(r.get(m)) and math.isfinite(r[m])]
            mean, lo, hi = mean_interval(vals)
            entry[m] = mean
            entry[f"{m}.ci95"] = [lo, hi]
            entry[f"{m}.n"] = len(vals)
        out.append(entry)
    return out


def write_outputs(result: SweepResult) -> dict[str, Path]:
    """``results.json``, ``results.csv``, ``summary.json`` and one plot per swept parameter."""
    spec, rows = result.spec, result.rows
    out = spec.out
    files: dict[str, Path] = {}
    summary = summarize(spec, rows)
    meta = {
        "experiment": spec.experiment,
        "params": spec.params,
        "grid": spec.grid,
        "seeds": list(spec.seeds),
        "source": str(spec.source) if spec.source else None,
        "dockrl": __version__,
        "code": code_fingerprint(),
    }
    files["json"] = out / "results.json"
    write_text_atomic(files["json"], json.dumps({**meta, "rows": rows}, indent=2) + "\n")
    files["summary"] = out / "summary.json"
    write_text_atomic(files["summary"], json.dumps({**meta, "points": summary}, indent=2) + "\n")
    columns: dict[str, None] = {}
    for row in rows:
        columns.update(dict.fromkeys(row))
    files["csv"] = out / "results.csv"
    with atomic_file(files["csv"], "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(columns))
        writer.writeheader()
        for row in rows:
            writer.writerow(
                {k: json.dumps(v) if isinstance(v, list) else v for k, v in row.items()}
            )
    from dockrl.evaluation.plots.sweep import sweep_plot

    metrics = metric_names(spec, rows)
    for param in spec.grid:
        others = [k for k in spec.grid if k != param]
        series: dict[str, list[tuple[Any, dict[str, Any]]]] = {}
        for point in summary:
            label = ", ".join(f"{k}={point[k]}" for k in others) or "all"
            series.setdefault(label, []).append((point[param], point))
        fig = sweep_plot(
            param,
            metrics[:4],
            series,
            title=f"{spec.experiment} sweep: {param} ({len(spec.seeds)} seeds; mean, 95% t)",
        )
        path = out / f"plot-{param}.png"
        fig.savefig(path, dpi=90)
        files[f"plot-{param}"] = path
    return files

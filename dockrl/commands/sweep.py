"""``dockrl sweep SWEEP.toml``: a grid of experiments with cached cells (thin CLI)."""

from __future__ import annotations

from pathlib import Path

import click

from dockrl.executors import EXECUTORS


@click.command(name="sweep")
@click.argument("sweep_file", type=click.Path(path_type=Path))
@click.option(
    "--executor",
    type=click.Choice(sorted(EXECUTORS)),
    default=None,
    help="Override the file's executor (local pool or Ray).",
)
@click.option("--address", default=None, help="Ray cluster address (with --executor ray).")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Cells in parallel.")
def command(
    sweep_file: Path, executor: str | None, address: str | None, workers: int | None
) -> None:
    """Run the grid of SWEEP_FILE (see docs/sweeps.md): one cell per grid point and seed.

    Finished cells are cached under OUT/cells/, so an interrupted sweep
    resumes. Writes OUT/results.{json,csv}, OUT/summary.json and one
    OUT/plot-<param>.png per swept parameter.
    """
    from dockrl.commands.progress_display import ProgressDisplay
    from dockrl.experiments.sweep import load_sweep, run_sweep

    spec = load_sweep(sweep_file)
    with ProgressDisplay(log_messages=True) as progress:
        result = run_sweep(
            spec, executor=executor, workers=workers, address=address, progress=progress
        )
    click.echo(f"{len(result.rows)} cells ({result.ran} ran, {result.cached} cached)")
    for name, path in result.files.items():
        click.echo(f"{name}: {path}")

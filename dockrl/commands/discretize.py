"""``dockrl discretize`` and ``dockrl coverage`` (thin CLI over the pipeline stages)."""

from __future__ import annotations

from pathlib import Path

import click

from dockrl.commands.progress_display import ProgressDisplay
from dockrl.datasets.hub.store import resolve_dataset

SPEC_HELP = "Spec TOML file or preset name (gridworld-25, dock-forward, dock-backward)."


@click.command(name="discretize")
@click.argument("dataset", type=click.Path(path_type=Path))
@click.option("--spec", required=True, help=SPEC_HELP)
@click.option("--out", required=True, type=click.Path(path_type=Path), help="Output dataset.")
@click.option("--no-coverage", is_flag=True, help="Skip the coverage report beside the output.")
@click.option("--overwrite", is_flag=True, help="Replace an existing dataset at --out.")
def command(dataset: Path, spec: str, out: Path, no_coverage: bool, overwrite: bool) -> None:
    """Add observation.state_bins, observation.state_index and action_index to DATASET."""
    dataset = resolve_dataset(dataset)  # a directory or a hub ref org/name[@rev]
    from dockrl.pipeline.stages.discretize import discretize_dataset

    with ProgressDisplay() as progress:
        result = discretize_dataset(
            dataset, out, spec, overwrite=overwrite, coverage=not no_coverage, progress=progress
        )
    click.echo(
        f"dataset: {result.output} ({result.n_episodes} episodes, {result.n_frames} frames,"
        f" {result.dropped_frames} frame(s) dropped)"
    )
    if result.coverage_dir is not None:
        frac = 100 * result.coverage["fraction_visited"]
        click.echo(f"coverage: {result.coverage_dir} ({frac:.2f}% of states visited)")


@click.command(name="coverage")
@click.argument("dataset", type=click.Path(path_type=Path))
@click.option("--out", required=True, type=click.Path(path_type=Path), help="Report directory.")
@click.option("--spec", default=None, help=SPEC_HELP + " Needed unless DATASET is discretized.")
@click.option("--overwrite", is_flag=True, help="Replace an existing report directory at --out.")
def coverage_command(dataset: Path, out: Path, spec: str | None, overwrite: bool) -> None:
    """State-space coverage of DATASET: coverage.json and coverage.png in --out."""
    dataset = resolve_dataset(dataset)  # a directory or a hub ref org/name[@rev]
    from dockrl.pipeline.stages.coverage import coverage_report

    report = coverage_report(dataset, out, spec, overwrite=overwrite)
    s = report.summary
    click.echo(
        f"coverage: {s['cells_visited']} / {s['n_states']} states"
        f" ({100 * s['fraction_visited']:.2f}%) over {s['n_frames']} frames"
    )
    click.echo(f"report: {report.json_path}, {report.png_path}")

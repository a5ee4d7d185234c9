"""``dockrl augment`` (thin CLI over :func:`dockrl.pipeline.stages.augment.augment_dataset`)."""

from __future__ import annotations

from pathlib import Path

import click

from dockrl.commands.discretize import SPEC_HELP
from dockrl.commands.progress_display import ProgressDisplay
from dockrl.datasets.hub.store import resolve_dataset


@click.command(name="augment")
@click.argument("dataset", type=click.Path(path_type=Path))
@click.option("--out", required=True, type=click.Path(path_type=Path), help="Output dataset.")
@click.option("--mirror", is_flag=True, help="Add the left-right mirror of every episode.")
@click.option(
    "--noise",
    "noise",
    default=None,
    metavar="SIGMA",
    help="Perception noise: a number scales the spec's [augment.noise] sigma;"
    " NAME=SIGMA,... sets it per variable (in the variable's units).",
)
@click.option("--copies", default=1, show_default=True, type=click.IntRange(min=1))
@click.option("--seed", default=0, show_default=True, type=int)
@click.option("--spec", default=None, help=SPEC_HELP + " Default: the dataset's stored spec.")
@click.option("--overwrite", is_flag=True, help="Replace an existing dataset at --out.")
def command(
    dataset: Path,
    out: Path,
    mirror: bool,
    noise: str | None,
    copies: int,
    seed: int,
    spec: str | None,
    overwrite: bool,
) -> None:
    """Mirror / perception-noise augmentation of DATASET with provenance (source untouched)."""
    dataset = resolve_dataset(dataset)  # a directory or a hub ref org/name[@rev]
    from dockrl.commands.parsing import parse_noise
    from dockrl.pipeline.stages.augment import augment_dataset

    with ProgressDisplay() as progress:
        result = augment_dataset(
            dataset,
            out,
            spec=spec,
            mirror=mirror,
            noise=parse_noise(noise),
            copies=copies,
            seed=seed,
            overwrite=overwrite,
            progress=progress,
        )
    kinds = ", ".join(f"{k}: {v}" for k, v in sorted(result.transforms.items()))
    click.echo(
        f"dataset: {result.output} ({result.n_episodes} episodes, {result.n_augmented}"
        f" augmented; {kinds}; {result.n_frames} frames)"
    )

"""``dockrl reproduce table1``: the grid-world experiment of the paper's Table 1."""

from __future__ import annotations

from pathlib import Path

import click

from dockrl.commands import choices


@click.command(name="table1")
@click.option("--seeds", default=10, show_default=True, type=click.IntRange(min=1))
@click.option("--json", "json_path", default=None, type=click.Path(path_type=Path))
@click.option("--trials", default=300, show_default=True, type=click.IntRange(min=0))
@click.option("--n-test", default=100, show_default=True, type=click.IntRange(min=2))
@click.option("--max-steps", default=50_000, show_default=True, type=click.IntRange(min=1))
@click.option(
    "--mode",
    type=click.Choice(choices.SELECTION_CHOICES),
    default="greedy-random",
    show_default=True,
    help="Test mode of the main rows (all modes are reported).",
)
@click.option("--goal", default="12,24", show_default=True, help="Goal cell x,y.")
@click.option("--wall", type=choices.wall_choice(), default="stay", show_default=True)
@click.option("--workdir", default=None, type=click.Path(path_type=Path), help="Keep the dataset.")
def command(
    seeds: int,
    json_path: Path | None,
    trials: int,
    n_test: int,
    max_steps: int,
    mode: str,
    goal: str,
    wall: str,
    workdir: Path | None,
) -> None:
    """Grid world 25 x 25: single vs Gaussian activation vs tele-operation vs random."""
    from dockrl.commands.parsing import parse_goal
    from dockrl.commands.progress_display import ProgressDisplay
    from dockrl.experiments.table1 import Table1Config, format_table1, reproduce_table1

    cfg = Table1Config(
        seeds=seeds, trials=trials, n_test=n_test, max_steps=max_steps, primary_mode=mode,
        goal=parse_goal(goal), wall=wall,
    )  # fmt: skip
    with ProgressDisplay() as progress:
        result = reproduce_table1(cfg, workdir=workdir, progress=progress)
    click.echo(format_table1(result))
    if json_path is not None:
        from dockrl.pipeline.stages.evaluate import write_summary

        click.echo(f"json: {write_summary(json_path, result.to_dict())}")

"""``dockrl reproduce table2|table3``: the paper's docking tables, measured (thin CLI)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from dockrl.commands import choices


def _options(fn: Any) -> Any:
    for opt in reversed(
        [
            click.option("--json", "json_path", type=click.Path(path_type=Path), default=None),
            click.option(
                "--test-trials",
                type=click.IntRange(min=1),
                default=None,
                help="Test trials per arm (default: the paper's; e.g. 200 for tight intervals).",
            ),
            click.option("--seed", default=0, show_default=True, type=int),
            click.option(
                "--perception",
                type=click.Choice(choices.PERCEPTION_CHOICES),
                default="analytic",
                show_default=True,
            ),
            click.option("--workers", default=1, show_default=True, type=click.IntRange(min=1)),
            click.option(
                "--selection",
                type=click.Choice(choices.SELECTION_CHOICES),
                default="greedy-random",
                show_default=True,
                help="Test-time action selection (see dockrl evaluate).",
            ),
            click.option(
                "--demos",
                type=click.IntRange(min=1),
                default=None,
                help="Override the number of demonstrations (default: the paper's).",
            ),
            click.option(
                "--operator-noise",
                type=float,
                default=0.1,
                show_default=True,
                help="Probability that the simulated operator presses a suboptimal key.",
            ),
            click.option(
                "--out",
                "workdir",
                type=click.Path(path_type=Path),
                default=None,
                help="Keep every artifact (MCAP, datasets, policies, evaluations) here.",
            ),
        ]
    ):
        fn = opt(fn)
    return fn


def _run(table: str, **kw: Any) -> None:
    from rich.console import Console

    from dockrl.experiments.table23 import format_table, reproduce_docking
    from dockrl.pipeline.stages.evaluate import write_summary

    json_path = kw.pop("json_path")
    console = Console(stderr=True)
    with console.status(f"reproduce {table}") as status:

        def stage(text: str) -> None:
            status.update(f"reproduce {table}: {text}")

        result = reproduce_docking(table, stage=stage, **kw)
    for line in format_table(result):
        click.echo(line)
    if json_path is not None:
        click.echo(f"JSON: {write_summary(json_path, result.to_dict())}")
    if result.workdir is not None:
        click.echo(f"artifacts: {result.workdir}")


@click.command(name="table2")
@_options
def table2_command(**kw: Any) -> None:
    """Backward docking (paper Table 2): 50 demos, 300 trials, 10 test trials."""
    _run("table2", **kw)


@click.command(name="table3")
@_options
def table3_command(**kw: Any) -> None:
    """Forward docking (paper Table 3): 9 demos, 300 repetitions, 25 test trials."""
    _run("table3", **kw)

"""``dockrl demo``: the whole pipeline on the built-in simulator, no arguments needed."""

from __future__ import annotations

import time
from pathlib import Path

import click
from rich.console import Console

from dockrl.commands import choices
from dockrl.commands.run import print_outcomes
from dockrl.pipeline.run.runner import StageOutcome


@click.command(name="demo")
@click.option(
    "--out",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("dockrl-demo"),
    show_default=True,
    help="Output directory (re-running re-uses finished stages).",
)
@click.option("--quick", is_flag=True, help="Fewer demos, trials and test episodes (~20 s).")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True)
@click.option(
    "--executor", type=click.Choice(choices.EXECUTOR_CHOICES), default="local", show_default=True
)
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--force", multiple=True, help="Re-run this stage ('all' for every stage).")
def command(
    out: Path, quick: bool, workers: int, executor: str, seed: int, force: tuple[str, ...]
) -> None:
    """Simulated tele-operation of forward docking -> MCAP -> ingest -> discretize ->
    train single and Gaussian -> evaluate -> one refinement iteration -> report.
    """
    from dockrl.commands.progress_display import ProgressDisplay
    from dockrl.experiments.demo import run_demo
    from dockrl.progress import say

    console = Console(stderr=True)
    t0 = time.perf_counter()
    display = ProgressDisplay(console=console)

    def on_event(event: str, o: StageOutcome) -> None:
        if event == "start":
            say(display, o.name, f"{o.kind} ...")
        elif event == "stage":
            console.print(f"  {o.name:16s} {o.status:7s} {o.seconds:6.1f} s")

    with display:
        result = run_demo(
            out,
            quick=quick,
            workers=workers,
            executor=executor,
            seed=seed,
            force=force,
            on_event=on_event,
            progress=display,
        )
    print_outcomes(Console(), result.outcomes, f"dockrl demo ({time.perf_counter() - t0:.0f} s)")
    click.echo(f"dataset: {result.dataset}")
    if result.viewer is not None:
        click.echo(f"viewer:  {result.viewer}")
    click.echo(f"report:  {result.report_html}")
    click.echo(f"json:    {result.report_json}")

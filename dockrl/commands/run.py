"""``dockrl run PIPELINE.toml``: run a declarative pipeline with caching."""

from __future__ import annotations

from pathlib import Path

import click
from rich.console import Console
from rich.table import Table

from dockrl.commands.progress_display import ProgressDisplay
from dockrl.pipeline.run.runner import Runner, StageOutcome, load_pipeline
from dockrl.progress import say


def _short(path: Path) -> str:
    """``path`` relative to the current directory when it is below it."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def outcomes_table(outcomes: list[StageOutcome], title: str, *, with_output: bool = True) -> Table:
    """The summary table printed at the end of a run (or a dry run)."""
    table = Table(title=title)
    cols = ["stage", "kind", "status", "seconds", "revision"] + (["output"] if with_output else [])
    for col in cols:
        table.add_column(col, overflow="fold")
    for o in outcomes:
        cells = [
            o.name,
            o.kind,
            o.status,
            f"{o.seconds:.1f}" if o.status == "ran" else "",
            (o.revision or "")[:12],
        ]
        table.add_row(*cells, *([_short(o.output)] if with_output else []))
    return table


def print_outcomes(console: Console, outcomes: list[StageOutcome], title: str) -> None:
    """Print the summary table; paths are never cropped: when the table with its output
    column would not fit the console, the outputs are listed under it, one per line."""
    wide = outcomes_table(outcomes, title)
    needed = console.measure(wide, options=console.options.update(max_width=100_000)).maximum
    if needed <= console.width:
        console.print(wide)
        return
    console.print(outcomes_table(outcomes, title, with_output=False))
    for o in outcomes:
        console.print(f"{o.name}: {_short(o.output)}", soft_wrap=True, highlight=False)


@click.command(name="run")
@click.argument("pipeline", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--force", "force", multiple=True, help="Re-run this stage (repeatable; 'all').")
@click.option("--dry-run", is_flag=True, help="Print the plan: which stages would run.")
def command(pipeline: Path, force: tuple[str, ...], dry_run: bool) -> None:
    """Run PIPELINE (TOML): stages whose inputs and parameters are unchanged are skipped.

    An interrupted run resumes at the first unfinished stage.
    """
    from dockrl.pipeline.run import kinds  # registers the built-in stage kinds

    del kinds
    spec = load_pipeline(pipeline)
    console = Console(stderr=True)
    display = ProgressDisplay(console=console)

    def on_event(event: str, o: StageOutcome) -> None:
        if event == "start":
            say(display, o.name, f"{o.kind} running ...")
        elif event == "stage" and not dry_run:
            console.print(f"  {o.name}: {o.status}")

    runner = Runner(spec, force=force, on_event=on_event, progress=display)
    with display:
        outcomes = runner.run(dry_run=dry_run)
    title = f"{spec.name}: plan" if dry_run else f"{spec.name}: done"
    print_outcomes(Console(), outcomes, title)

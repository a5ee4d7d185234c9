"""``dockrl run PIPELINE.toml``: run a declarative pipeline with caching."""

from __future__ import annotations

from pathlib import Path

import click
from rich.console import Console
from rich.table import Table

from dockrl.pipeline.run.runner import Runner, StageOutcome, load_pipeline


def _short(path: Path) -> str:
    """``path`` relative to the current directory when it is below it."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def outcomes_table(outcomes: list[StageOutcome], title: str) -> Table:
    """The summary table printed at the end of a run (or a dry run)."""
    table = Table(title=title)
    for col in ("stage", "kind", "status", "seconds", "revision", "output"):
        table.add_column(col)
    for o in outcomes:
        table.add_row(
            o.name,
            o.kind,
            o.status,
            f"{o.seconds:.1f}" if o.status == "ran" else "",
            (o.revision or "")[:12],
            _short(o.output),
        )
    return table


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
    status = console.status("")

    def on_event(event: str, o: StageOutcome) -> None:
        if event == "start":
            status.update(f"[bold]{o.name}[/] ({o.kind}) running ...")
        elif event == "stage" and not dry_run:
            console.print(f"  {o.name}: {o.status}")

    def progress(msg: str) -> None:
        status.update(msg)

    runner = Runner(spec, force=force, on_event=on_event, progress=progress)
    with status:
        outcomes = runner.run(dry_run=dry_run)
    title = f"{spec.name}: plan" if dry_run else f"{spec.name}: done"
    Console().print(outcomes_table(outcomes, title))

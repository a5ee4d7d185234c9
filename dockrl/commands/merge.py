"""``dockrl merge``: several datasets of the same features -> one (no re-encode)."""

from __future__ import annotations

from pathlib import Path

import click


@click.command(name="merge")
@click.argument("datasets", nargs=-1, required=True)
@click.option("--out", required=True, type=click.Path(path_type=Path), help="Output dataset.")
@click.option("--repo", default=None, help="Also commit the result to this hub repo (org/name).")
@click.option("--hub", "hub_dir", type=click.Path(path_type=Path), default=None, help="Hub dir.")
@click.option("--message", default=None, help="Commit message (with --repo).")
@click.option("--overwrite", is_flag=True, help="Replace an existing dataset at --out.")
def command(
    datasets: tuple[str, ...],
    out: Path,
    repo: str | None,
    hub_dir: Path | None,
    message: str | None,
    overwrite: bool,
) -> None:
    """Merge DATASETS (directories or hub refs org/name[@rev]) into --out, in order.

    Episodes of the first dataset, then the second, ...; video segments are
    reused as encoded, statistics merged exactly, tasks re-indexed, every
    episode's source recorded in meta/dockrl.json. With --repo the result
    is committed with every input as a parent.
    """
    from dockrl.datasets.hub.merge import commit_merged, resolve_inputs
    from dockrl.datasets.hub.store import Hub
    from dockrl.datasets.lerobot.merge import merge_datasets
    from dockrl.io.outputs import refuse_overlap

    needs_hub = repo is not None or any(not Path(d).expanduser().is_dir() for d in datasets)
    hub = Hub(hub_dir) if needs_hub else None
    if hub is not None:  # --overwrite never takes the hub with it
        refuse_overlap(out, [hub.root])
    inputs = resolve_inputs(list(datasets), hub)
    result = merge_datasets(
        [path for _, path, _ in inputs], out, names=list(datasets), overwrite=overwrite
    )
    click.echo(
        f"dataset: {result.output} ({result.n_episodes} episodes, {result.n_frames} frames"
        f" from {len(inputs)} datasets)"
    )
    if repo is not None and hub is not None:
        rev = commit_merged(
            hub, repo, result.output, inputs, message=message or f"merge {' '.join(datasets)}"
        )
        click.echo(f"revision: {rev.spec} (parents: {', '.join(p[:12] for p in rev.parents)})")

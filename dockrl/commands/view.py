"""``dockrl view``: a static viewer of a dataset (thin CLI over dockrl.viewer)."""

from __future__ import annotations

from pathlib import Path

import click


@click.command(name="view")
@click.argument("dataset")
@click.option(
    "--out",
    type=click.Path(path_type=Path),
    default=None,
    help="Viewer directory (default: DATASET.view beside the dataset; ./NAME.view for a hub ref).",
)
@click.option(
    "--episodes", default=None, help="Episodes to include, e.g. 0,3,5 or 2-4 (default: all)."
)
@click.option(
    "--copy-videos",
    is_flag=True,
    help="Copy the videos beside the page (default: reference the dataset's; hub refs: copied).",
)
@click.option(
    "--hub",
    "hub_dir",
    type=click.Path(path_type=Path),
    default=None,
    help="Hub directory for a DATASET given as org/name[@rev] (default: $DOCKRL_HUB).",
)
def command(
    dataset: str, out: Path | None, episodes: str | None, copy_videos: bool, hub_dir: Path | None
) -> None:
    """Write a self-contained viewer (one index.html) of DATASET: a directory or org/name[@rev].

    Open the printed index.html in a browser (file://, no server, no network):
    each episode's camera next to its state, action and reward over time.
    """
    from dockrl.commands.parsing import parse_episode_list
    from dockrl.datasets.hub.store import Hub
    from dockrl.viewer import write_viewer

    chosen = parse_episode_list(episodes, "--episodes") if episodes is not None else None
    result = write_viewer(
        dataset,
        out,
        episodes=chosen or None,
        copy_videos=copy_videos,
        hub=Hub(hub_dir) if hub_dir is not None else None,
    )
    extra = f", {len(result.copied_videos)} video file(s) copied" if result.copied_videos else ""
    click.echo(f"viewer: {result.index_html} ({len(result.episodes)} episodes{extra})")
    click.echo(f"open:   {result.index_html.resolve().as_uri()}")

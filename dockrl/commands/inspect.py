"""``dockrl inspect``: what recordings hold, and a topic-map skeleton to start from."""

from __future__ import annotations

import json
from pathlib import Path

import click

from dockrl.commands import choices
from dockrl.datasets.recordings.ros2_schemas import ROS2_DISTROS


@click.command(name="inspect")
@click.argument("paths", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of tables.")
@click.option(
    "--suggest-map",
    "suggest",
    type=click.Path(path_type=Path),
    default=None,
    help="Write a commented topic-map skeleton (every guess marked GUESS) to this file.",
)
@click.option(
    "--ros-distro",
    "ros_distro",
    type=click.Choice(ROS2_DISTROS),
    default=None,
    help="ROS 2 typestore for bags without message definitions (default: humble).",
)
@click.option(
    "--state-topic",
    default=None,
    help="With --suggest-map: map this topic as the state instead of guessing.",
)
@click.option(
    "--action-topic",
    default=None,
    help="With --suggest-map: map this topic as the action instead of guessing (it may be "
    "the state topic).",
)
@click.option(
    "--on-error",
    type=choices.on_error_choice(),
    default="fail",
    show_default=True,
    help="fail: the first unreadable input stops; skip: it is left out with a warning line.",
)
def command(
    paths: tuple[Path, ...],
    as_json: bool,
    suggest: Path | None,
    ros_distro: str | None,
    state_topic: str | None,
    action_topic: str | None,
    on_error: str,
) -> None:
    """Per recording PATH (MCAP, ROS 1 .bag, rosbag2 bag dir / .db3, or directories of them):
    format, duration, and per topic its type, encoding, count, rate and first/last time."""
    from dockrl.datasets.recordings.inspect import format_summary, inspect_json, summarize
    from dockrl.datasets.recordings.model import find_recordings
    from dockrl.errors import DockrlError, SourceError

    if suggest is not None and suggest.exists():
        msg = f"{suggest}: already exists (not overwritten)"
        raise DockrlError(msg)
    inputs, summaries = [], []
    for path in find_recordings(list(paths)):
        try:
            summaries.append(summarize(path, ros_distro=ros_distro))
        except DockrlError as err:
            if on_error == "fail":
                raise
            click.echo(f"warning: skipped: {err}", err=True)
            continue
        inputs.append(path)
    if not inputs:
        msg = f"{paths[0]}: no input could be read (every one was skipped)"
        raise SourceError(msg)
    if as_json:
        click.echo(json.dumps(inspect_json(summaries), indent=2))
    else:
        for s in summaries:
            click.echo(format_summary(s))
    if suggest is not None:
        from dockrl.datasets.recordings.suggest import suggest_map

        text = suggest_map(
            inputs,
            summaries,
            ros_distro=ros_distro,
            state_topic=state_topic,
            action_topic=action_topic,
        )
        suggest.write_text(text, encoding="utf-8")
        click.echo(
            f"suggested topic map: {suggest} (confirm every GUESS, delete what does not apply)",
            err=as_json,
        )

"""``dockrl ingest``: recordings (MCAP, ROS 1 / ROS 2 bags) → a LeRobot v3.0 dataset (thin CLI)."""

from __future__ import annotations

from pathlib import Path

import click

from dockrl.commands import choices
from dockrl.datasets.recordings.plausible import implausible
from dockrl.datasets.recordings.ros2_schemas import ROS2_DISTROS
from dockrl.pipeline.stages.defaults import default_of
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from dockrl.pipeline.stages.ingest_report import big_endian_as_is


@click.command(name="ingest")
@click.argument("inputs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--topic-map",
    "topic_map",
    required=True,
    type=click.Path(path_type=Path),
    help="TOML topic map (docs/topic-map.md).",
)
@click.option("--out", required=True, type=click.Path(path_type=Path), help="Dataset directory.")
@click.option(
    "--workers",
    default=1,
    show_default=True,
    type=click.IntRange(min=0),
    help="0 = all in this process, 1 = decode in a reader thread, N >= 2 = N shards written "
    "in parallel and merged (same dataset content whatever N).",
)
@click.option(
    "--encoder-threads",
    "encoder_threads",
    type=click.IntRange(min=1),
    default=None,
    help="Threads per video encoder (default: the codec's own; cores / N with N shards).",
)
@click.option(
    "--on-error",
    type=choices.on_error_choice(),
    default=default_of(IngestOptions, "on_error"),
    show_default=True,
    help="fail: a bad file stops the run, nothing is written; skip: leave it out.",
)
@click.option(
    "--report",
    type=click.Path(path_type=Path),
    default=None,
    help="Ingest report JSON (default: DIR.ingest-report.json beside the dataset).",
)
@click.option(
    "--video-codec",
    type=choices.video_codec_choice(),
    default=default_of(IngestOptions, "video_codec"),
    show_default=True,
)
@click.option("--image-mode", is_flag=True, help="Store images as PNG in the parquet, not video.")
@click.option("--overwrite", is_flag=True, help="Replace an existing dataset at --out.")
@click.option(
    "--executor",
    type=click.Choice(choices.EXECUTOR_CHOICES),
    default="local",
    show_default=True,
    help="Shards in local worker processes or as Ray tasks (--workers of them).",
)
@click.option("--address", default=None, help="Ray cluster address (default: a local instance).")
@click.option(
    "--ros-distro",
    "ros_distro",
    type=click.Choice(ROS2_DISTROS),
    default=None,
    help="ROS 2 typestore for topics the recordings do not define (bags without message "
    "definitions whose metadata names no distribution, empty MCAP schemas; default: the "
    "topic map's ros_distro, else humble).",
)
@click.option(
    "--task",
    "task",
    default=None,
    help="The task the recordings were made in (a task file or task id), kept in the "
    "sidecar (default: the task of a teleop_report.json in an input directory).",
)
@click.option(
    "--environment-state/--no-environment-state",
    "environment_state",
    default=None,
    help="Write observation.environment_state (= the state) when there is no camera, for "
    "image-free LeRobot policies (default: the topic map's environment_state; "
    "teleop-sim's maps turn it on).",
)
def command(
    inputs: tuple[Path, ...],
    topic_map: Path,
    out: Path,
    workers: int,
    encoder_threads: int | None,
    on_error: str,
    report: Path | None,
    video_codec: str,
    image_mode: bool,
    overwrite: bool,
    executor: str,
    address: str | None,
    ros_distro: str | None,
    task: str | None,
    environment_state: bool | None,
) -> None:
    """Ingest INPUTS into one LeRobot v3.0 dataset.

    INPUTS: MCAP files, ROS 1 .bag files, rosbag2 bag directories (metadata.yaml +
    .db3/.mcap; one input) or .db3 files, or directories searched for them.
    """
    from dockrl.commands.progress_display import ProgressDisplay

    with ProgressDisplay() as progress:
        options = IngestOptions(
            workers=workers,
            on_error=on_error,
            report_path=report,
            video_codec=video_codec,
            image_mode=image_mode,
            overwrite=overwrite,
            executor=executor,
            address=address,
            ros_distro=ros_distro,
            encoder_threads=encoder_threads,
            task=task,
            environment_state=environment_state,
        )
        result = ingest(list(inputs), topic_map, out, options, progress=progress)
    summary = result.report["summary"]
    click.echo(
        f"dataset: {result.output} ({summary['episodes']} episodes, {summary['frames']} frames"
        f", {summary['files_skipped']} file(s) skipped)"
    )
    click.echo(f"report: {result.report_path}")
    for line in implausible(result.report):
        click.echo(f"warning: {line}", err=True)
    big = big_endian_as_is(result.report)
    if big:
        click.echo(
            f"warning: {', '.join(big)}: the CDR header says big-endian, decoded as such (rare "
            "in ROS 2; if the values look wrong, list them in the topic map's cdr_little_endian)",
            err=True,
        )

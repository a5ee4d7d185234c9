"""``dockrl teleop-sim``: simulated tele-operated demonstrations as MCAP (thin CLI)."""

from __future__ import annotations

from pathlib import Path

import click

from dockrl.commands import choices
from dockrl.commands.parsing import as_flags
from dockrl.commands.progress_display import ProgressDisplay
from dockrl.errors import PipelineError
from dockrl.evaluation.envs.docking.teleop import END_MODES
from dockrl.pipeline.stages.defaults import default_of
from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations

#: The options' parameters -> their flags (library errors re-worded with them).
FLAGS = {
    "n_episodes": "--episodes",
    "starts": "--starts",
    "suboptimal_prob": "--operator-noise",
    "perception": "--perception",
    "end_on": "--end-on",
    "max_steps": "--max-steps",
    "seed": "--seed",
}
STAGE = "teleop-sim: "


@click.command(name="teleop-sim")
@click.option(
    "--env",
    "env",
    default=None,
    type=choices.teleop_task_choice(),
    help="Registered task to demonstrate (a docking task or a task file's).",
)
@click.option(
    "--task",
    "task",
    default=None,
    help="A task file (TOML, docs/tasks.md) whose operator drives its env, or a task id.",
)
@click.option(
    "--episodes",
    type=click.IntRange(min=1),
    default=None,
    help="Episodes to tele-operate (default with --starts: one per start pose).",
)
@click.option("--out", required=True, type=click.Path(path_type=Path), help="Output directory.")
@click.option(
    "--seed",
    default=default_of(TeleopOptions, "seed"),
    show_default=True,
    type=int,
    help="Seed of the whole run.",
)
@click.option(
    "--perception",
    type=click.Choice(choices.PERCEPTION_CHOICES),
    default=default_of(TeleopOptions, "perception"),
    show_default=True,
    help="rendered: pybullet camera + ArUco, and camera images in the MCAP.",
)
@click.option(
    "--starts",
    type=click.Path(path_type=Path),
    default=None,
    help="JSON list of start poses [x, y, yaw] (m, m, rad), cycled over the episodes.",
)
@click.option(
    "--operator-noise",
    type=click.FloatRange(0.0, 1.0),
    default=default_of(TeleopOptions, "suboptimal_prob"),
    show_default=True,
    help="Probability that the operator presses a suboptimal key.",
)
@click.option(
    "--end-on",
    type=click.Choice(END_MODES),
    default=default_of(TeleopOptions, "end_on"),
    show_default=True,
    help="perception: a demo ends when the robot's goal test fires (as at test time); "
    "operator: as soon as the true pose is docked.",
)
@click.option("--keep-failed", is_flag=True, help="Also keep unsuccessful demonstrations.")
@click.option("--overwrite", is_flag=True, help="Delete MCAP files already in --out first.")
@click.option(
    "--max-steps",
    type=click.IntRange(min=1),
    default=default_of(TeleopOptions, "max_steps"),
    show_default=True,
    help="Per episode.",
)
def command(
    env: str | None,
    task: str | None,
    episodes: int | None,
    out: Path,
    seed: int,
    perception: str,
    starts: Path | None,
    operator_noise: float,
    end_on: str,
    keep_failed: bool,
    overwrite: bool,
    max_steps: int,
) -> None:
    """Record simulated tele-operated demonstrations, one MCAP file per episode.

    A docking task's expert operator, or a task file's operator function.
    """
    from dockrl.pipeline.stages.teleop import load_starts

    if (env is None) == (task is None):
        msg = "--task: give --env ID or --task FILE (one of them)"
        raise PipelineError(msg)
    poses = load_starts(starts) if starts is not None else None
    try:
        options = TeleopOptions(
            n_episodes=episodes,
            seed=seed,
            perception=perception,
            starts=poses,
            suboptimal_prob=operator_noise,
            keep_failed=keep_failed,
            max_steps=max_steps,
            end_on=end_on,
            overwrite=overwrite,
        )
    except PipelineError as err:  # "teleop-sim: n_episodes: ..." -> "--episodes: ..."
        with as_flags(FLAGS):
            raise PipelineError(str(err).removeprefix(STAGE)) from err
    with ProgressDisplay() as progress:
        report = record_demonstrations(
            task if task is not None else str(env), out, options, progress=progress
        )
    summary = report.to_dict()
    mean = f"mean {summary['mean_steps_kept']:.1f} steps" if report.kept else "none kept"
    click.echo(
        f"{report.kept} of {report.attempts} demonstrations kept, {report.discarded} discarded "
        f"({', '.join(f'{k}: {v}' for k, v in report.outcomes.items())}); {mean}"
    )
    click.echo(f"MCAP files: {report.output}")
    click.echo(f"topic map:  {report.topic_map}")
    click.echo(f"report:     {report.output / 'teleop_report.json'}")

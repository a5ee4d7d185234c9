"""``dockrl evaluate``: a policy in simulation -> outcome counts, steps, CIs, Fig. 8 (thin CLI)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import click

from dockrl.commands import choices
from dockrl.commands.progress_display import ProgressDisplay
from dockrl.errors import PipelineError
from dockrl.evaluation.envs.outcome import OUTCOMES
from dockrl.pipeline.stages.defaults import default_of
from dockrl.pipeline.stages.evaluate import EvaluateOptions, EvaluateOutput, evaluate

#: The library's parameter names in its errors -> this command's flags.
FLAGS = {"plot_episodes": "--plot-episodes", "out_dir": "--out DIR"}


def format_summary(s: dict[str, Any]) -> list[str]:
    """Human-readable lines of an evaluation summary.

    >>> format_summary({"episodes": 2, "success": 1, "success_ci": [0.09, 0.91],
    ...     "false_positive": 0, "false_positive_ci": [0.0, 0.66], "aborted": 1,
    ...     "aborted_ci": [0.09, 0.91], "mean_steps_success": 12.0,
    ...     "std_steps_success": 0.0, "ci95_steps_success": 0.0})[0]
    'success         1 / 2  (50.0%, 95% CI 9.0-91.0%)'
    """
    n = s["episodes"]
    lines = []
    for key in OUTCOMES:
        k = s[key]
        lo, hi = s[f"{key}_ci"]
        rate = 100.0 * k / n if n else math.nan
        lines.append(f"{key:<15} {k} / {n}  ({rate:.1f}%, 95% CI {100 * lo:.1f}-{100 * hi:.1f}%)")
    mean = s["mean_steps_success"]
    if mean is not None and math.isfinite(mean):
        lines.append(
            f"steps on success: {mean:.2f} ± {s['std_steps_success']:.2f} (STD), "
            f"95% CI ± {s['ci95_steps_success']:.2f}"
        )
    else:
        lines.append("steps on success: n/a (no success)")
    reasons = s.get("abort_reasons") or {}
    if reasons:
        lines.append("aborted by: " + ", ".join(f"{k} {v}" for k, v in reasons.items()))
    return lines


@click.command(name="evaluate")
@click.argument("policy", type=click.Path(path_type=Path))
@click.option("--env", "env", default=None, type=choices.task_choice(), help="A registered task.")
@click.option(
    "--task",
    "task",
    default=None,
    help="A task file (TOML, docs/tasks.md) or a registered task id; default with neither: "
    "the task the policy's data came from.",
)
@click.option(
    "--runs",
    "runs",
    multiple=True,
    type=click.Path(path_type=Path),
    help="Runs of POLICY recorded on the robot (MCAP / bags, files or directories; "
    "needs --topic-map): their outcomes instead of a simulator's.",
)
@click.option(
    "--topic-map",
    "topic_map",
    type=click.Path(path_type=Path),
    default=None,
    help="Topic map of the --runs (state, action and the [success] or [reward] topic).",
)
@click.option(
    "--reward-threshold",
    type=float,
    default=None,
    help="--runs without a [success] topic: success is a return of at least this.",
)
@click.option("--episodes", type=click.IntRange(min=1), default=None, help="Test trials.")
@click.option("--seed", default=default_of(EvaluateOptions, "seed"), show_default=True, type=int)
@click.option("--json", "json_path", type=click.Path(path_type=Path), default=None)
@click.option("--workers", default=1, show_default=True, type=click.IntRange(min=1))
@click.option(
    "--perception",
    type=click.Choice(choices.PERCEPTION_CHOICES),
    default=default_of(EvaluateOptions, "perception"),
    show_default=True,
)
@click.option(
    "--plot-episodes",
    default="",
    help="Comma-separated episode indices to draw as Fig. 8 PNGs (needs --out).",
)
@click.option(
    "--out",
    "out_dir",
    type=click.Path(path_type=Path),
    default=None,
    help="Directory for summary.json, trajectories.jsonl and fig8_episode_<i>.png.",
)
@click.option(
    "--selection",
    type=click.Choice(choices.SELECTION_CHOICES),
    default=default_of(EvaluateOptions, "selection"),
    show_default=True,
    help="Arg-max with random ties (random where nothing was learnt), arg-max with the "
    "policy's tie rule, or the softmax of Eq. 3.",
)
@click.option(
    "--max-steps", type=click.IntRange(min=1), default=None, help="Abort episodes after this."
)
@click.option(
    "--starts",
    type=click.Path(path_type=Path),
    default=None,
    help="JSON list of start poses [x, y, yaw] (docking) or [x, y] (grid), cycled.",
)
@click.option(
    "--executor",
    type=click.Choice(choices.EXECUTOR_CHOICES),
    default="local",
    show_default=True,
    help="Run episodes on the local process pool or as Ray tasks.",
)
@click.option("--address", default=None, help="Ray cluster address (default: a local instance).")
@click.option("--overwrite", is_flag=True, help="Replace an existing --out / --json.")
def command(
    policy: Path,
    env: str | None,
    task: str | None,
    runs: tuple[Path, ...],
    topic_map: Path | None,
    reward_threshold: float | None,
    episodes: int | None,
    seed: int,
    json_path: Path | None,
    workers: int,
    perception: str,
    plot_episodes: str,
    out_dir: Path | None,
    selection: str,
    max_steps: int | None,
    starts: Path | None,
    executor: str,
    address: str | None,
    overwrite: bool,
) -> None:
    """Evaluate POLICY (a policy directory) for --episodes test trials in simulation,
    or from its --runs recorded on the robot."""
    from dockrl.commands.parsing import as_flags, parse_episode_list
    from dockrl.pipeline.stages.evaluate import load_start_list

    if runs or topic_map is not None:
        _robot_runs(
            policy, runs, topic_map, reward_threshold, env or task, out_dir, json_path, overwrite
        )
        return
    if episodes is None:
        msg = "--episodes: needed (or --runs DIR --topic-map MAP for robot runs)"
        raise PipelineError(msg)
    if env is not None and task is not None:
        msg = "--task: give --env ID or --task FILE, not both"
        raise PipelineError(msg)
    with as_flags(FLAGS):
        options = EvaluateOptions(
            episodes=episodes,
            seed=seed,
            workers=workers,
            perception=perception,
            plot_episodes=parse_episode_list(plot_episodes),
            out_dir=out_dir,
            json_path=json_path,
            selection=selection,
            max_steps=max_steps,
            starts=load_start_list(starts) if starts is not None else None,
            executor=executor,
            address=address,
            overwrite=overwrite,
        )
    with as_flags(FLAGS), ProgressDisplay() as progress:
        out = evaluate(policy, task if task is not None else env, options, progress=progress)
    _echo(out)


def _echo(out: EvaluateOutput) -> None:
    """The warnings, the outcome table and where the outputs are."""
    for warning in out.warnings:
        click.echo(f"warning: {warning}", err=True)
    for line in format_summary(out.summary):
        click.echo(line)
    if out.json_path is not None:
        click.echo(f"summary JSON: {out.json_path}")
    if out.output is not None:
        click.echo(f"trajectories: {out.trajectories}")
        for p in out.plots:
            click.echo(f"Fig. 8:       {p}")


def _robot_runs(
    policy: Path,
    runs: tuple[Path, ...],
    topic_map: Path | None,
    reward_threshold: float | None,
    env: str | None,
    out_dir: Path | None,
    json_path: Path | None,
    overwrite: bool,
) -> None:
    """``evaluate POLICY --runs RUNS --topic-map MAP``: the outcome table of robot runs."""
    from dockrl.pipeline.stages.robot_runs import RUNS, evaluate_runs

    if not runs or topic_map is None:
        msg = "--runs and --topic-map: give both (the runs and how to read them)"
        raise PipelineError(msg)
    if env is not None:
        msg = f"--env/--task {env} and --runs: give one of them (a simulator or robot runs)"
        raise PipelineError(msg)
    out = evaluate_runs(
        policy,
        runs,
        topic_map,
        reward_threshold=reward_threshold,
        out_dir=out_dir,
        json_path=json_path,
        overwrite=overwrite,
    )
    for line in format_summary(out.summary):
        click.echo(line)
    if out.json_path is not None:
        click.echo(f"summary JSON: {out.json_path}")
    if out.output is not None:
        click.echo(f"runs:         {out.output / RUNS}")

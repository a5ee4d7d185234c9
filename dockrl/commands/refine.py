"""``dockrl refine``: the incremental refinement loop with its retrain report."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import click

from dockrl.commands import choices
from dockrl.commands.parsing import as_flags
from dockrl.errors import PipelineError
from dockrl.evaluation.report import ReportPaths
from dockrl.pipeline.refine.loop import RefineConfig, RefineResult
from dockrl.pipeline.refine.options import RefineOptions, TaskRefineOptions
from dockrl.pipeline.stages.defaults import default_of

R = RefineConfig()  # the loop's defaults (one place: the config dataclass)
ARMS = ",".join(R.arms)
#: library parameters -> the flags that give them (errors name the flags)
FLAGS = {"recordings and overwrite=True": "--add and --overwrite", "overwrite": "--overwrite"}


def _cells(text: str) -> tuple[int, ...]:
    try:
        cells = tuple(int(v) for v in text.split(","))
    except ValueError as err:
        msg = f"--cells: {text!r}: expected comma-separated integers, e.g. 4,4,3"
        raise PipelineError(msg) from err
    return cells


@click.command(name="refine")
@click.argument("dataset")
@click.argument("more_recordings", nargs=-1, type=click.Path(path_type=Path))
@click.option(
    "--env",
    type=choices.docking_task_choice(),
    default=None,
    help="The simulator (or --runs: runs recorded on the robot).",
)
@click.option(
    "--task",
    "task",
    default=None,
    help="A task file (or registered task id): refine on its env with its operator "
    "(default without --env: the task recorded in DATASET).",
)
@click.option(
    "--runs",
    "runs",
    multiple=True,
    type=click.Path(path_type=Path),
    help="Runs recorded on the robot with the policy of this iteration (MCAP / bags): "
    "evaluated instead of a simulator; needs --operator human and --topic-map.",
)
@click.option(
    "--topic-map",
    "topic_map",
    type=click.Path(path_type=Path),
    default=None,
    help="Topic map of the --runs (state, action, [success] or [reward]).",
)
@click.option(
    "--reward-threshold",
    type=float,
    default=None,
    help="--runs without a [success] topic: success is a return of at least this.",
)
@click.option(
    "--iterations", type=int, default=R.iterations, show_default=True, help="Iteration budget."
)
@click.option("--demos-per-iteration", type=int, default=R.demos_per_iteration, show_default=True)
@click.option("--max-demos", type=int, default=None, help="Demonstration budget (per arm).")
@click.option(
    "--eval-episodes",
    type=int,
    default=R.eval_episodes,
    show_default=True,
    help="Held-out evaluation starts, the same for every arm and iteration.",
)
@click.option("--target-success", type=float, default=R.target_success, show_default=True)
@click.option("--out", "out", type=click.Path(path_type=Path), required=True)
@click.option("--hub", "hub", type=click.Path(path_type=Path), default=None)
@click.option("--repo", default=None, help="Hub repo org/name (default: the dataset's).")
@click.option(
    "--activation",
    type=click.Choice(choices.ACTIVATION_CHOICES),
    default=default_of(RefineOptions, "activation"),
)
@click.option("--trials", type=int, default=default_of(RefineOptions, "trials"), show_default=True)
@click.option("--seed", type=int, default=R.seed, show_default=True)
@click.option(
    "--strategy",
    default=None,
    help="One arm: takeover | failed-starts | random (same as --arms STRATEGY).",
)
@click.option(
    "--arms",
    default=ARMS,
    show_default=True,
    help="Strategies compared on the same evaluation starts (random is the control arm).",
)
@click.option(
    "--takeover-back",
    type=int,
    default=R.takeover_back,
    show_default=True,
    help="Take over this many steps before a failure when no unlearnt state was entered.",
)
@click.option(
    "--run-budget/--stop-at-target",
    default=False,
    show_default=True,
    help="Run every iteration even after every arm reached --target-success.",
)
@click.option(
    "--cells", default=",".join(map(str, R.cells)), show_default=True, help="Failure grid cells."
)
@click.option(
    "--operator",
    type=choices.operator_choice(),
    default=default_of(RefineOptions, "operator"),
    show_default=True,
    help="sim: the simulated tele-operator records; human: write requests and stop.",
)
@click.option(
    "--perception",
    type=click.Choice(choices.PERCEPTION_CHOICES),
    default=default_of(RefineOptions, "perception"),
)
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True)
@click.option("--tag-prefix", default="", help="Prefix of the hub tags and branches.")
@click.option(
    "--add",
    "add",
    multiple=True,
    type=click.Path(path_type=Path),
    help="Recordings (MCAP, ROS 1 .bag, rosbag2 bag dirs / .db3) answering "
    "requests/iteration-k.json; continues the run in --out.",
)
@click.option(
    "--overwrite",
    is_flag=True,
    help="Replace a non-empty --out (a refine run there is otherwise continued).",
)
def command(**given: Any) -> None:
    """Train, evaluate, ask for demonstrations where the policy fails, retrain.

    DATASET is a discretized dataset directory or a hub ref org/name[@rev].
    Each arm (--arms) adds demonstrations by its strategy: takeover (the
    operator takes over failed episodes where the policy went wrong),
    failed-starts (from where episodes failed) or random (the control).
    Writes DIR/report.{md,html,json}; with --operator human writes
    DIR/requests/iteration-k.json (poses, perceived states, pictures of
    the failed paths) and stops until `--add FILE...`. Running again with
    the same --out continues that run; any other non-empty --out is refused
    unless --overwrite.
    """
    from dockrl.pipeline.refine.outdir import check_resume
    from dockrl.pipeline.refine.robot import is_robot_run

    f = _Flags(**given)
    recordings = f.recordings()
    with as_flags(FLAGS):
        check_resume(recordings, f.overwrite)
    config = f.config()
    robot_run = is_robot_run(f.out)  # a run over robot runs keeps its settings
    if f.runs or f.topic_map is not None or robot_run:
        _robot(f, config, recordings, robot_run)
    elif f.task is not None or (f.env is None and _recorded_task(f.dataset, f.hub)):
        _task(f, config, recordings)
    else:
        _docking(f, config, recordings)


@dataclass(frozen=True)
class _Flags:
    """The command line as given (click's parameters, one field each)."""

    dataset: str
    more_recordings: tuple[Path, ...]
    env: str | None
    task: str | None
    runs: tuple[Path, ...]
    topic_map: Path | None
    reward_threshold: float | None
    iterations: int
    demos_per_iteration: int
    max_demos: int | None
    eval_episodes: int
    target_success: float
    out: Path
    hub: Path | None
    repo: str | None
    activation: str
    trials: int
    seed: int
    strategy: str | None
    arms: str
    takeover_back: int
    run_budget: bool
    cells: str
    operator: str
    perception: str
    workers: int
    tag_prefix: str
    add: tuple[Path, ...]
    overwrite: bool

    def recordings(self) -> list[Path]:
        """``--add FILE...`` (the files after the first one come as arguments)."""
        if self.more_recordings and not self.add:
            msg = f"{self.more_recordings[0]}: unexpected argument (recordings go after --add)"
            raise PipelineError(msg)
        return [*self.add, *self.more_recordings]

    def config(self) -> RefineConfig:
        """The loop's configuration."""
        return RefineConfig(
            iterations=self.iterations,
            demos_per_iteration=self.demos_per_iteration,
            eval_episodes=self.eval_episodes,
            target_success=self.target_success,
            max_demos=self.max_demos,
            seed=self.seed,
            arms=_arms(self.arms, self.strategy),
            takeover_back=self.takeover_back,
            stop_at_target=not self.run_budget,
            cells=_cells(self.cells),
        )


def _arms(arms: str, strategy: str | None) -> tuple[str, ...]:
    """``--arms`` as a tuple; ``--strategy S`` is ``--arms S`` (not both, unless the same)."""
    arm_list = tuple(a.strip() for a in arms.split(",") if a.strip())
    if strategy is not None:
        if arms != ARMS and arm_list != (strategy,):
            msg = f"--strategy {strategy} and --arms {arms}: give one of them"
            raise PipelineError(msg)
        arm_list = (strategy,)
    return arm_list


def _print(result: RefineResult, paths: ReportPaths, config: RefineConfig, again: str) -> None:
    """The rows, demos to target, what to do next and where the report is."""
    for row in result.rows:
        lo, hi = row["success_ci"]
        diff = ""
        if row.get("diff_vs_control") is not None:
            dlo, dhi = row["diff_ci"]
            diff = (
                f" vs {row['control_arm']} {row['diff_vs_control']:+.3f} [{dlo:+.3f}, {dhi:+.3f}]"
            )
        click.echo(
            f"{row['arm']:>13} iteration {row['iteration']}: {row['revision']} "
            f"success {row['success']}/{row['n_eval']} [{lo:.2f}, {hi:.2f}] "
            f"demos +{row['demos_added']}{diff}"
        )
    for arm in result.arms:
        reached = result.demos_to_target(arm)
        click.echo(
            f"{arm:>13} demos to {config.target_success:g}: "
            + ("not reached" if reached is None else str(reached))
        )
    if result.request_file is not None:
        click.echo(f"requested demonstrations: {result.request_file}")
        click.echo(f"record them, then: {again} --add FILE...")
    elif result.runs_policy is not None:
        click.echo(f"run this policy on the robot and record the runs: {result.runs_policy}")
        click.echo(f"then: {again} --runs RUNS...")
    else:
        click.echo(f"stopped: {result.stop_reason}")
    click.echo(f"report: {paths.markdown} {paths.html} {paths.json}")


def _docking(f: _Flags, config: RefineConfig, recordings: list[Path]) -> None:
    """``refine --env``: the loop on the docking simulator."""
    from dockrl.commands.progress_display import ProgressDisplay
    from dockrl.pipeline.refine.docking_run import run_refine

    if f.env is None:
        msg = "--env: needed (or --runs RUNS --topic-map MAP for robot runs, or --task FILE)"
        raise PipelineError(msg)
    options = RefineOptions(f.activation, f.trials, f.repo, f.tag_prefix, env=f.env,
                            operator=f.operator, perception=f.perception,
                            workers=f.workers)  # fmt: skip
    with ProgressDisplay(log_messages=True) as progress, as_flags(FLAGS):
        result, paths = run_refine(
            f.dataset, f.out, config, options, hub=f.hub, recordings=recordings,
            overwrite=f.overwrite, progress=progress,
        )  # fmt: skip
    _print(result, paths, config, f"dockrl refine {f.dataset} --env {f.env} --out {f.out}")


def _robot(f: _Flags, config: RefineConfig, recordings: list[Path], robot_run: bool) -> None:
    """``refine --runs``: the loop over runs recorded on the robot."""
    from dockrl.commands.progress_display import ProgressDisplay
    from dockrl.pipeline.refine.robot import RobotSettings, run_robot_refine

    if f.env is not None or (f.operator != "human" and not robot_run):
        msg = "--runs: robot runs take --operator human and no --env (there is no simulator)"
        raise PipelineError(msg)
    if config.arms == R.arms:  # the default arms: one arm on a robot
        config = replace(config, arms=(R.arms[0],))
    settings = RobotSettings(f.activation, f.trials, f.repo, f.tag_prefix, f.topic_map,
                             f.reward_threshold)  # fmt: skip
    with ProgressDisplay(log_messages=True) as progress:
        result, paths = run_robot_refine(
            f.dataset, f.out, config, settings, runs=f.runs, recordings=recordings, hub=f.hub,
            progress=progress,
        )  # fmt: skip
    _print(result, paths, config, f"dockrl refine {f.dataset} --out {f.out}")


def _recorded_task(dataset: str, hub: Path | None) -> bool:
    """Whether DATASET records a task file's task (refine then runs on it)."""
    from dockrl.errors import DockrlError
    from dockrl.pipeline.refine.task import dataset_task

    try:
        found = dataset_task(dataset, hub)
    except DockrlError:
        return False  # the docking path reports the dataset's problems
    return found is not None and found.definition is not None


def _task(f: _Flags, config: RefineConfig, recordings: list[Path]) -> None:
    """``refine --task``: the loop on a task file's env with its operator."""
    from dockrl.commands.progress_display import ProgressDisplay
    from dockrl.pipeline.refine.task import run_task_refine

    if f.env is not None:
        msg = f"--task {f.task} and --env {f.env}: give one of them"
        raise PipelineError(msg)
    if recordings or f.operator != "sim":
        msg = "--task: the task's operator records the demonstrations "
        msg += "(no --add / --operator human)"
        raise PipelineError(msg)
    options = TaskRefineOptions(f.activation, f.trials, f.repo, f.tag_prefix, task=f.task,
                                workers=f.workers)  # fmt: skip
    with ProgressDisplay(log_messages=True) as progress:
        result, paths = run_task_refine(
            f.dataset, f.out, config, options, hub=f.hub, progress=progress, overwrite=f.overwrite
        )
    where = f" --task {f.task}" if f.task is not None else ""
    _print(result, paths, config, f"dockrl refine {f.dataset}{where} --out {f.out}")

"""The refinement loop on a task file's task (``dockrl refine DATASET --task FILE|ID``).

A generic Gymnasium env cannot be put into a pose, so a *start* is a reset
seed: the workspace is one axis ``reset_seed`` and a request's pose is
``(reset_seed, step)``. Evaluation episodes run through
:func:`dockrl.evaluation.rollouts.evaluate_policy` with the task's factory
(the same reset seeds every iteration, from the loop's evaluation seed);
every failed episode keeps its path, with where all action values were
equal (unlearnt).

Strategies:

- ``random``: the task's operator demonstrates from fresh reset seeds.
- ``takeover``: for a failed episode, reset with its seed, replay its actions
  up to the take-over step (the first unlearnt state, else ``takeover_back``
  steps before the end) with :func:`~dockrl.evaluation.tasks.gym_task.replay_prefix`,
  which checks every state against the evaluation's; the operator continues
  from there. The recorded demonstration is the *continuation only* (the
  prefix is the policy's, not the operator's). An env that does not replay
  deterministically is one :class:`~dockrl.errors.TaskFileError` line that
  says ``--arms random`` still works.
- ``failed-starts`` draws seeds near the failed episodes' seeds, which means nothing
  for an env (reset seeds have no neighbourhood); use ``takeover`` or ``random``.

Recordings go through the real stages: MCAP files written by the teleop
recorder, ingested with the base dataset's topic map, discretized with its
spec, merged and committed to the hub, as the docking loop does
(:mod:`dockrl.pipeline.refine.wiring`). A request the operator fails (3 tries
with fresh operator noise) is left out.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.errors import PipelineError, TaskFileError
from dockrl.evaluation.report import ReportPaths
from dockrl.evaluation.tasks.registry import Task
from dockrl.executors import Executor, using_executor
from dockrl.pipeline.refine.failure_regions import Workspace
from dockrl.pipeline.refine.hub_store import HubStore, default_repo
from dockrl.pipeline.refine.loop import (
    EpisodeOutcomes,
    EpisodePath,
    RefineConfig,
    Refiner,
    RefineResult,
    RefineStages,
    Request,
    derive_seed,
)
from dockrl.pipeline.refine.options import TaskRefineOptions
from dockrl.pipeline.refine.outdir import STATE_FILE, check_run_out
from dockrl.pipeline.refine.report import write_refine_report
from dockrl.pipeline.refine.wiring import train_stage, unlearnt_flags, wire_stages
from dockrl.pipeline.stages.teleop_task import drive
from dockrl.progress import Progress, say
from dockrl.training.hyperparameters import TRIALS

FloatArray = NDArray[np.float64]
#: The one workspace axis of a generic task: the reset seed.
SEED_WORKSPACE = Workspace(("reset_seed",), (0.0,), (float(2**31 - 1),))
#: Names of a request's pose components.
POSE_NAMES = ("reset_seed", "step")
#: Operator attempts per request (fresh operator noise each time).
TRIES = 3


def seeds_to_poses(starts: FloatArray) -> FloatArray:
    """Workspace points (n, 1) -> poses ``(reset_seed, 0)`` (n, 2).

    >>> seeds_to_poses(np.array([[3.7], [0.2]])).tolist()
    [[3.0, 0.0], [0.0, 0.0]]
    """
    seeds = np.floor(np.asarray(starts, dtype=np.float64).reshape(-1, 1))
    return np.hstack([seeds, np.zeros_like(seeds)])


def poses_to_seeds(poses: FloatArray) -> FloatArray:
    """Poses (n, 2) (or seeds (n, 1)) -> workspace points (n, 1)."""
    arr = np.asarray(poses, dtype=np.float64)
    return arr.reshape(len(arr), -1)[:, :1]


def _episode_path(policy: Any, episode: Any) -> EpisodePath:
    """A failed episode's path: poses ``(seed, t)``, its states, where it was unlearnt."""
    perceived = np.array(
        [[np.nan if v is None else v for v in row] for row in episode.perceived], dtype=np.float64
    )
    poses = np.array([[float(episode.seed), float(t)] for t in range(len(perceived))])
    return EpisodePath(poses, perceived, tuple(episode.actions), unlearnt_flags(policy, perceived))


@dataclass
class TaskStages:
    """Train / evaluate / collect of a task file's task (one process; episodes on ``executor``)."""

    task: Task
    activation: str = "gaussian"
    trials: int = TRIALS
    workers: int = 1
    operator_noise: float = 0.1
    executor: Executor | None = None
    max_steps: int = 1000

    @property
    def definition(self) -> Any:
        d = self.task.definition
        if d is None:
            msg = f"refine: task: {self.task.id!r} is not a task file's task"
            raise PipelineError(msg)
        return d

    def train(self, dataset: Path, out: Path, seed: int) -> Path:
        """Supervised SARSA on ``dataset``; returns the policy directory."""
        return train_stage(self.activation, self.trials)(dataset, out, seed)

    def evaluate(
        self, policy: Path, n: int, seed: int, poses: FloatArray | None
    ) -> EpisodeOutcomes:
        """``n`` episodes from the reset seeds of ``seed`` (the same every iteration)."""
        from dockrl.evaluation.rollouts import evaluate_policy
        from dockrl.training.policy import Policy

        pol = Policy.load(policy)
        res = evaluate_policy(
            pol, self.task.entry_point, n, seed=seed, workers=self.workers,
            record_trajectories=True, executor=self.executor,
        )  # fmt: skip
        seeds = np.array([[float(e.seed)] for e in res.episodes], dtype=np.float64).reshape(-1, 1)
        paths = {
            i: _episode_path(pol, e) for i, e in enumerate(res.episodes) if e.outcome != "success"
        }
        return EpisodeOutcomes(
            seeds,
            tuple(e.outcome for e in res.episodes),
            tuple(int(e.steps) for e in res.episodes),
            seeds_to_poses(seeds),
            paths,
        )

    def collect(self, requests: Sequence[Request], out: Path, seed: int) -> list[tuple[Path, int]]:
        """The task's operator records one MCAP per request it manages (see the module doc)."""
        from dockrl.evaluation.tasks.gym_task import TaskEnv
        from dockrl.pipeline.stages.teleop_task import operator_of

        d = self.definition
        operator = operator_of(d)
        env = TaskEnv(d)
        out.mkdir(parents=True, exist_ok=True)
        got: list[tuple[Path, int]] = []
        try:
            for i, req in enumerate(requests):
                for attempt in range(TRIES):
                    rng = np.random.default_rng(derive_seed(seed, i, attempt))
                    ep = self._demonstrate(env, operator, req, rng, f"request {i}")
                    if ep.outcome == "success" and ep.actions:
                        path = out / f"request_{i:03d}.mcap"
                        _write_episode(path, d, ep, {"refine": req.provenance, "try": attempt})
                        got.append((path, i))
                        break
        finally:
            env.close()
        return got

    def _demonstrate(self, env: Any, operator: Any, req: Request, rng: Any, where: str) -> Any:
        """One operator episode for ``req``: from a reset (random) or a replayed prefix."""
        from dockrl.evaluation.tasks.gym_task import replay_prefix

        seed = int(req.pose[0])
        prefix = req.provenance.get("prefix_actions")
        if prefix is None:
            obs, info = env.reset(seed=seed)
        else:
            names = list(self.definition.action_names)
            states = req.provenance.get("prefix_states") or []
            try:
                obs, info = replay_prefix(
                    env, seed, [names.index(a) for a in prefix], states, where=f"refine: {where}"
                )
            except TaskFileError as err:
                msg = f"{err} (take-over needs a deterministic env; --arms random still works)"
                raise TaskFileError(msg) from err
        return drive(env, operator, obs, info, rng, self.operator_noise, self.max_steps, where)


def _write_episode(path: Path, d: Any, ep: Any, meta: dict[str, Any]) -> None:
    from dockrl.pipeline.stages.teleop_task import _write

    _write(path, d, ep, meta)


def _recorded(dataset: str | Path, hub: Any) -> Any:
    from dockrl.datasets.hub.store import resolve_dataset
    from dockrl.datasets.lerobot.reader import DatasetReader

    return DatasetReader(resolve_dataset(str(dataset), hub=hub)).sidecar.task


def dataset_task(dataset: str | Path, hub: Any) -> Task | None:
    """The task recorded in the dataset's sidecar (None: none recorded)."""
    from dockrl.evaluation.tasks.registry import recorded_task

    record = _recorded(dataset, hub)
    return None if record is None else recorded_task(record, f"{dataset}: meta/dockrl.json")


def task_of(
    dataset: str | Path, task: str | Path | Task | None, hub: Any
) -> tuple[Task, str | None]:
    """The task to refine on (``task``, else the dataset's) and a warning naming both
    when a given task is not the one recorded in the dataset (None: they agree)."""
    from dockrl.evaluation.tasks.registry import resolve_task, task_mismatch

    warning = None
    if task is None:
        found = dataset_task(dataset, hub)
        if found is None:
            msg = f"{dataset}: meta/dockrl.json: task: none recorded; give --task FILE|ID"
            raise PipelineError(msg)
    else:
        found = task if isinstance(task, Task) else resolve_task(task, field="task")
        warning = task_mismatch(found, _recorded(dataset, hub), f"{dataset}: meta/dockrl.json")
    if found.definition is None:
        msg = f"task: {found.id!r} is a built-in docking task; use --env {found.id}"
        raise PipelineError(msg)
    return found, warning


def run_task_refine(
    dataset: str | Path,
    out_dir: Path | str,
    config: RefineConfig,
    options: TaskRefineOptions,
    *,
    hub: Any = None,
    overwrite: bool = False,
    progress: Progress | None = None,
) -> tuple[RefineResult, ReportPaths]:
    """Run the loop on ``options.task`` (None: the dataset's recorded task); write the report.

    A given task that is not the dataset's recorded one is a warning (on
    ``progress``) naming both, and the run goes on with the given one.

    The simulated operator records every request (``operator="human"`` and
    ``--add`` are the docking and robot loops' only, for now). An ``out_dir``
    holding the same run continues it (:meth:`Refiner.run`).
    """
    from dockrl.datasets.hub.store import Hub

    o = options
    hub_obj = hub if isinstance(hub, Hub) else Hub(hub)
    found, warning = task_of(dataset, o.task, hub_obj)
    if warning is not None:
        say(progress, "refine", f"warning: {warning}")
    out = Path(out_dir)
    check_run_out(out, overwrite, Path(str(dataset)).expanduser(), hub_obj.root)
    store = HubStore(hub_obj, o.repo or default_repo(dataset), tag_prefix=o.tag_prefix)
    tag_prefix = o.tag_prefix
    if (overwrite or not (out / STATE_FILE).is_file()) and store.claim_prefix(
        config.arms
    ) != tag_prefix:
        tag_prefix = store.tag_prefix
    run = {"task": found.id, "activation": o.activation, "trials": o.trials, "repo": store.repo,
           "tag_prefix": tag_prefix}  # fmt: skip
    config = replace(config, params={**config.params, "run": run})
    with using_executor(o.executor, workers=o.workers) as ex:
        ts = TaskStages(found, o.activation, o.trials, o.workers, o.operator_noise, ex)
        refiner = Refiner(_stages(ts, store), config, out)
        refiner.progress = progress
        local, spec = store.base(dataset)
        result = refiner.run(local, spec, overwrite=overwrite)
    meta = {"dataset": str(dataset), "task": found.id, "repo": store.repo,
            "activation": o.activation}  # fmt: skip
    paths = write_refine_report(
        result,
        SEED_WORKSPACE,
        title=f"Incremental refinement: {dataset} (task {found.id}, {o.activation} activation)",
        metadata=meta,
    )
    return result, paths


def _stages(ts: TaskStages, store: HubStore) -> RefineStages:
    return wire_stages(
        store,
        SEED_WORKSPACE,
        train=ts.train,
        evaluate=ts.evaluate,
        collect=ts.collect,
        to_pose=seeds_to_poses,
        to_start=poses_to_seeds,
        pose_names=POSE_NAMES,
        takeover_prefix=True,
    )

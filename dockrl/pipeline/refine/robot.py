"""The refinement loop on a robot without a simulator (``dockrl refine --runs``).

The loop of :mod:`dockrl.pipeline.refine.loop` with the robot in place of
the simulator: ``evaluate`` scores runs recorded on the robot
(:func:`dockrl.pipeline.stages.robot_runs.score_runs`, with the runs' topic
map) instead of rolling out episodes, and a human operator records the
demonstrations. One round:

1. ``dockrl refine DATASET --runs RUNS --topic-map MAP --operator human --out DIR``
   trains the iteration-0 policy (the same as ``dockrl train`` with the same
   ``--trials`` / ``--activation``: training is deterministic), scores the runs
   (recorded with that policy) and writes ``DIR/requests/iteration-1.json``:
   for take-over, the state where the policy went wrong in a failed run (its
   first unlearnt frame, else ``--takeover-back`` frames before its end),
   with the run's file and frame;
2. ``--add FILE...`` ingests the demonstrations (the dataset's own topic map),
   commits the new revision and retrains, then pauses again (status
   ``awaiting_runs``) naming the new policy to run on the robot;
3. ``--runs RUNS2`` scores those runs and goes on (requests, or the stop).

Workspace coordinates are the state itself (the spec's variables and
ranges): a take-over "pose" is the state to bring the robot to. The robot
has one policy per arm after the first additions, so a robot run compares
no arms: it runs one strategy (``takeover`` by default).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.errors import PipelineError
from dockrl.evaluation.report import ReportPaths
from dockrl.pipeline.refine.failure_regions import Workspace
from dockrl.pipeline.refine.hub_store import HubStore, default_repo
from dockrl.pipeline.refine.loop import (
    EpisodeOutcomes,
    EpisodePath,
    RefineConfig,
    Refiner,
    RefineResult,
    Request,
    RunsNeeded,
    load_config,
)
from dockrl.pipeline.refine.options import RunSettings
from dockrl.pipeline.refine.outdir import STATE_FILE, read_json
from dockrl.pipeline.refine.report import write_refine_report
from dockrl.pipeline.refine.wiring import train_stage, wire_stages
from dockrl.pipeline.stages.robot_runs import RunsEvaluation
from dockrl.progress import Progress
from dockrl.training.hyperparameters import TRIALS

#: ``state.json`` ``config.params.run.env`` of a robot run
ROBOT = "robot"


def state_workspace(dataset: Path) -> Workspace:
    """The variables and ranges of a discretized dataset's spec: the loop's workspace."""
    from dockrl.datasets.lerobot.reader import DatasetReader

    bundle = DatasetReader(dataset).sidecar.spec
    if bundle is None:
        msg = f"{dataset}: meta/dockrl.json: spec: missing (refine needs a discretized dataset)"
        raise PipelineError(msg)
    vs = bundle.discretizer.variables
    return Workspace(
        tuple(v.name for v in vs),
        tuple(float(v.lo) for v in vs),
        tuple(float(v.hi) if v.hi > v.lo else float(v.lo) + 1.0 for v in vs),
    )


@dataclass
class RobotStages:
    """The robot's stages: train as in simulation, evaluate from recorded runs."""

    topic_map: Path
    activation: str = "gaussian"
    trials: int = TRIALS
    reward_threshold: float | None = None
    takeover_back: int = 3
    #: the runs for the next evaluation (consumed by it; None: ask for them)
    runs: list[Path] | None = None
    #: request index -> (run file, first frame of its path) of the last evaluation
    sources: dict[int, tuple[str, int]] = field(default_factory=dict)

    def train(self, dataset: Path, out: Path, seed: int) -> Path:
        """Supervised SARSA on ``dataset``; returns the policy directory."""
        return train_stage(self.activation, self.trials)(dataset, out, seed)

    def evaluate(
        self, policy: Path, n: int, seed: int, poses: NDArray[np.float64] | None
    ) -> EpisodeOutcomes:
        """The outcomes of the runs given for ``policy``; :class:`RunsNeeded` without any."""
        from dockrl.datasets.recordings.topic_map import load_topic_map
        from dockrl.pipeline.stages.robot_runs import score_runs
        from dockrl.training.policy import Policy

        if self.runs is None:
            raise RunsNeeded(policy)
        runs, self.runs = self.runs, None
        ev = score_runs(
            runs,
            load_topic_map(self.topic_map),
            Policy.load(policy),
            reward_threshold=self.reward_threshold,
            keep=self.takeover_back + 1,
        )
        outcomes, offsets = runs_outcomes(ev)
        self.sources = {i: (ev.runs[i].file, off) for i, off in offsets.items()}
        return outcomes

    def describe(self, request: Request, path: EpisodePath | None, stem: Path) -> dict[str, Any]:
        """A take-over request's run file and frame (where to take over in that run)."""
        prov = request.provenance
        if "episode" not in prov or int(prov["episode"]) not in self.sources:
            return {}
        file, offset = self.sources[int(prov["episode"])]
        return {"run": file, "frame": offset + int(prov.get("step", 0))}


def _path(run: Any) -> tuple[EpisodePath, int]:
    """A failed run's window as an :class:`EpisodePath`, and the frame of its first row."""
    rows = np.array([f.state for f in run.window], dtype=np.float64)
    actions = tuple(f.action for f in run.window[:-1])
    path = EpisodePath(rows, rows, actions, tuple(f.unlearnt for f in run.window))
    return path, int(run.window[0].index)


def runs_outcomes(ev: RunsEvaluation) -> tuple[EpisodeOutcomes, dict[int, int]]:
    """Scored runs as the loop's :class:`EpisodeOutcomes` (starts = first states; a
    failed run's path is its window) and each path's first frame in its run."""
    n = len(ev.runs)
    starts = np.array([r.start for r in ev.runs], dtype=np.float64).reshape(n, -1)
    paths, offsets = {}, {}
    for i, r in enumerate(ev.runs):
        if not r.success and r.window:
            paths[i], offsets[i] = _path(r)
    outcomes = tuple(r.outcome for r in ev.runs)
    steps = tuple(r.frames for r in ev.runs)
    return EpisodeOutcomes(starts, outcomes, steps, starts, paths), offsets


def build_robot_refiner(
    stages: RobotStages, out: Path, config: RefineConfig, store: HubStore, workspace: Workspace
) -> Refiner:
    """A refiner whose evaluations are robot runs and whose operator is a human
    (no ``collect``; workspace coordinates are the poses)."""
    wired = wire_stages(
        store,
        workspace,
        train=stages.train,
        evaluate=stages.evaluate,
        pose_names=workspace.names,
        describe=stages.describe,
    )
    return Refiner(wired, config, out)


def is_robot_run(out: Path | str) -> bool:
    """Whether ``out`` holds a refine run over robot runs."""
    path = Path(out) / STATE_FILE
    if not path.is_file():
        return False
    run = read_json(path).get("config", {}).get("params", {}).get("run", {})
    return bool(run.get("env") == ROBOT)


@dataclass(frozen=True)
class RobotSettings(RunSettings):
    """A robot refine run's own settings (kept in ``state.json`` as ``params.run``):
    the :class:`~dockrl.pipeline.refine.options.RunSettings` and how to read the runs."""

    topic_map: Path | None = None
    reward_threshold: float | None = None

    def params(self, repo: str) -> dict[str, Any]:
        """``params.run`` of ``state.json`` (``env = "robot"``)."""
        tmap = None if self.topic_map is None else str(Path(self.topic_map).resolve())
        return {
            "env": ROBOT,
            "activation": self.activation,
            "operator": "human",
            "trials": self.trials,
            "repo": repo,
            "tag_prefix": self.tag_prefix,
            "topic_map": tmap,
            "reward_threshold": self.reward_threshold,
        }


def _settings(
    out: Path, config: RefineConfig, given: RobotSettings
) -> tuple[bool, RefineConfig, RobotSettings]:
    """(started, config, settings): a started run's saved ones (its topic map unless
    given again), else the given ones."""
    if not (out / STATE_FILE).is_file():
        return False, config, given
    config = load_config(out)
    saved = dict(config.params.get("run", {}))
    settings = RobotSettings(
        saved["activation"],
        int(saved["trials"]),
        saved["repo"],
        saved["tag_prefix"],
        given.topic_map or Path(saved["topic_map"]),
        saved.get("reward_threshold"),
    )
    return True, config, settings


def _check(started: bool, runs: Sequence[Path], recordings: Sequence[Path], s: RobotSettings,
           config: RefineConfig) -> None:  # fmt: skip
    """PipelineError before any work for a combination a robot run cannot take."""
    if runs and recordings:
        msg = "--runs and --add: give one of them (runs after the policy, demos after requests)"
        raise PipelineError(msg)
    if not started and not runs:
        msg = "--runs: a robot refine run starts from runs of the base policy (and --topic-map)"
        raise PipelineError(msg)
    if s.topic_map is None:
        msg = "--topic-map: needed with --runs (how to read the runs)"
        raise PipelineError(msg)
    if len(config.arms) != 1:
        msg = f"--arms {','.join(config.arms)}: robot runs refine one arm (e.g. --arms takeover)"
        raise PipelineError(msg)


def run_robot_refine(
    dataset: str | Path,
    out_dir: Path | str,
    config: RefineConfig,
    settings: RobotSettings,
    *,
    runs: Sequence[Path] = (),
    recordings: Sequence[Path] = (),
    hub: Any = None,
    progress: Progress | None = None,
) -> tuple[RefineResult, ReportPaths]:
    """Start, or continue with ``runs`` / ``recordings``, a refine run over robot runs.

    A new run needs ``runs`` and ``settings.topic_map``; a continued one takes its
    settings from ``DIR/state.json`` (the topic map too, unless given again).
    """
    from dockrl.datasets.hub.store import Hub

    out = Path(out_dir)
    started, config, s = _settings(out, config, settings)
    _check(started, runs, recordings, s, config)
    hub_obj = hub if isinstance(hub, Hub) else Hub(hub)
    store = HubStore(hub_obj, s.repo or default_repo(dataset), tag_prefix=s.tag_prefix)
    config = replace(config, params={**config.params, "run": s.params(store.repo)})
    given_runs = [Path(p) for p in runs] if runs else None
    stages = RobotStages(Path(str(s.topic_map)), s.activation, s.trials, s.reward_threshold,
                         config.takeover_back, given_runs)  # fmt: skip
    if started:
        workspace = Workspace.from_dict(read_json(out / STATE_FILE)["workspace"])
        refiner = build_robot_refiner(stages, out, config, store, workspace)
        refiner.progress = progress
        result = refiner.resume(list(recordings)) if recordings else refiner.resume_runs()
    else:
        local, revision = store.base(dataset)
        workspace = state_workspace(local)
        refiner = build_robot_refiner(stages, out, config, store, workspace)
        refiner.progress = progress
        result = refiner.run(local, revision)
    meta = {"dataset": str(dataset), "env": ROBOT, "repo": store.repo, "activation": s.activation}
    title = f"Incremental refinement on the robot: {dataset} ({s.activation} activation)"
    return result, write_refine_report(result, workspace, title=title, metadata=meta)

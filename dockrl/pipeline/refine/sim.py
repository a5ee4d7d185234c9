"""The refinement loop wired to the real stages (``dockrl refine``).

:func:`build_sim_refiner` builds a :class:`~dockrl.pipeline.refine.Refiner`
whose stages are: ``train`` (:func:`dockrl.pipeline.stages.train.train_policy`),
``evaluate`` (:func:`dockrl.evaluation.rollouts.evaluate_policy` in the
docking simulator, start poses as the scenario's start parameters),
``collect`` (the simulated tele-operator recording MCAP from the requested
starts; ``None`` with ``operator="human"``), ``ingest`` with the base
dataset's topic map, ``discretize`` with its spec, merge, and commits to a
hub (:class:`~dockrl.pipeline.refine.data.HubStore`). :func:`run_refine`
runs (or, with recordings, resumes) it and writes the report.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.datasets.sidecar import Sidecar
from dockrl.errors import EvaluationError, PipelineError
from dockrl.evaluation.report import Figure, ReportPaths, Section
from dockrl.executors import Executor, using_executor
from dockrl.pipeline.refine.data import (
    HubStore,
    merge_datasets,
    poses_to_starts,
    start_to_pose,
    start_workspace,
    summarize_dataset,
)
from dockrl.pipeline.refine.failure_regions import Workspace
from dockrl.pipeline.refine.loop import (
    CONTROL,
    TARGETED,
    EpisodeOutcomes,
    RefineConfig,
    Refiner,
    RefineResult,
    RefineStages,
    load_config,
)
from dockrl.pipeline.refine.report import write_refine_report

#: Who records the requested demonstrations: the simulated tele-operator or a human.
OPERATORS = ("sim", "human")


def _scenario(env: str) -> Any:
    from dockrl.evaluation.tasks import get_task

    try:
        return get_task(env, docking=True, field="env").scenario
    except EvaluationError as err:
        raise PipelineError(str(err)) from err


def default_repo(dataset: str | Path) -> str:
    """``local/<name>`` for a directory, the ref's repo for a hub ref.

    >>> default_repo("lab/dock@v1"), default_repo("/tmp/my demos")
    ('lab/dock', 'local/my-demos')
    """
    path = Path(str(dataset)).expanduser()
    text = str(dataset)
    if not path.is_dir() and re.match(r"^[A-Za-z0-9][\w.-]*/[A-Za-z0-9][\w.-]*(@.*)?$", text):
        return text.partition("@")[0]
    name = re.sub(r"[^A-Za-z0-9._-]+", "-", path.name).strip("-.") or "dataset"
    return f"local/{name}"


def _reference_sidecar(reference: Path) -> Sidecar:
    from dockrl.datasets.reader import DatasetReader

    return DatasetReader(reference).sidecar


def _missing(reference: Path, key: str) -> PipelineError:
    msg = f"{reference}: meta/dockrl.json: {key}: missing (the base dataset must come from "
    msg += "dockrl ingest + discretize)"
    return PipelineError(msg)


def ingest_like(recordings: Sequence[Path], reference: Path, out: Path) -> Path:
    """Ingest MCAP ``recordings`` with the topic map stored in ``reference``."""
    from dockrl.datasets.topic_map import parse_topic_map
    from dockrl.pipeline.stages.ingest import ingest

    raw = _reference_sidecar(reference).topic_map
    if raw is None:
        raise _missing(reference, "topic_map")
    tmap = parse_topic_map(raw, f"{reference}/meta/dockrl.json: topic_map")
    report = out.parent / f"{out.name}.ingest-report.json"
    return Path(ingest(list(recordings), tmap, out, workers=0, report_path=report).dataset)


def discretize_like(dataset: Path, reference: Path, out: Path) -> Path:
    """Discretize ``dataset`` with the spec stored in ``reference``."""
    from dockrl.pipeline.stages.discretize import discretize_dataset

    bundle = _reference_sidecar(reference).spec
    if bundle is None:
        raise _missing(reference, "spec")
    return Path(discretize_dataset(dataset, out, bundle, coverage=False).output)


def _has_cameras(dataset: str | Path, hub: Any) -> bool:
    """Whether the base dataset has image/video features (recordings need a camera)."""
    from dockrl.datasets.hub import resolve_dataset
    from dockrl.datasets.reader import DatasetReader

    info = DatasetReader(resolve_dataset(str(dataset), hub=hub)).info
    return any(f.dtype in ("video", "image") for f in info.features.values())


def _check_actions(dataset: str | Path, hub: Any, env: str) -> None:
    """PipelineError before any work when the dataset's actions are not the env's."""
    from dockrl.datasets.hub import resolve_dataset
    from dockrl.datasets.reader import DatasetReader
    from dockrl.evaluation.docking.robot import ACTIONS

    found = DatasetReader(resolve_dataset(str(dataset), hub=hub)).sidecar.action_names
    names = list(found) if found is not None else None
    if names is not None and names != list(ACTIONS):
        msg = f"{dataset}: meta/dockrl.json: actions: {names} are not the {env} actions {ACTIONS}"
        raise PipelineError(msg)


@dataclass
class SimStages:
    """Callables of the simulator wiring (picklable-free; one process)."""

    env: str
    scenario: Any
    activation: str = "gaussian"
    trials: int = 300
    perception: str = "analytic"
    workers: int = 1
    operator_noise: float = 0.1
    #: perception the tele-operator records with; "rendered" when the base
    #: dataset has camera features (its topic map then needs camera topics)
    record_perception: str | None = None
    #: where the evaluation episodes run (None: a local pool of ``workers``)
    executor: Executor | None = None

    def train(self, dataset: Path, out: Path, seed: int) -> Path:
        """Supervised SARSA on ``dataset``; returns the policy directory."""
        from dockrl.pipeline.stages.train import TrainConfig, fit_policy, load_training_data

        # fit + save, without train_policy's fields.png (the report draws the fields it needs)
        cfg = TrainConfig(activation=self.activation, trials=self.trials, seed=seed)
        return Path(fit_policy(load_training_data(dataset), cfg).save(out))

    def evaluate(self, policy: Path, n: int, seed: int) -> EpisodeOutcomes:
        """Greedy rollouts from random starts; starts as start parameters."""
        from dockrl.evaluation.rollouts import evaluate_policy
        from dockrl.training.policy import Policy

        res = evaluate_policy(
            Policy.load(policy),
            self.env,
            n,
            seed=seed,
            workers=self.workers,
            record_trajectories=False,
            env_kwargs={"perception": self.perception},
            executor=self.executor,
        )
        poses = np.array([e.start[:3] for e in res.episodes], dtype=np.float64).reshape(-1, 3)
        return EpisodeOutcomes(
            poses_to_starts(self.scenario, poses),
            tuple(e.outcome for e in res.episodes),
            tuple(int(e.steps) for e in res.episodes),
        )

    def collect(self, starts: NDArray[np.float64], out: Path, seed: int) -> list[Path]:
        """The simulated tele-operator records one MCAP per requested start."""
        from dockrl.pipeline.stages.teleop import record_demonstrations

        poses = [start_to_pose(self.scenario, s) for s in np.asarray(starts).tolist()]
        report = record_demonstrations(
            self.env,
            None,
            out,
            seed=seed,
            perception=self.record_perception or self.perception,
            starts=poses,
            suboptimal_prob=self.operator_noise,
        )
        return list(report.files)


def build_sim_refiner(
    env: str,
    out_dir: Path | str,
    config: RefineConfig,
    *,
    store: HubStore,
    activation: str = "gaussian",
    operator: str = "sim",
    perception: str = "analytic",
    workers: int = 1,
    trials: int = 300,
    record_perception: str | None = None,
    executor: Executor | None = None,
) -> tuple[Refiner, Workspace]:
    """A refiner over the docking simulator (see the module docstring)."""
    if operator not in OPERATORS:
        msg = f"--operator: {operator}: expected one of {list(OPERATORS)}"
        raise PipelineError(msg)
    scenario = _scenario(env)
    sim = SimStages(
        env,
        scenario,
        activation,
        trials,
        perception,
        workers,
        record_perception=record_perception,
        executor=executor,
    )
    workspace = start_workspace(scenario)
    stages = RefineStages(
        train=sim.train,
        evaluate=sim.evaluate,
        ingest=ingest_like,
        discretize=discretize_like,
        merge=merge_datasets,
        summarize=summarize_dataset,
        commit=store.commit,
        workspace=workspace,
        collect=sim.collect if operator == "sim" else None,
    )
    return Refiner(stages, config, out_dir), workspace


# --- report hooks ---------------------------------------------------------------
def _before_after(result: RefineResult) -> list[tuple[str, dict[str, Any]]]:
    """(label, row) of the base and the last iteration of each arm, without repeats."""
    arms = [a for a in (TARGETED, CONTROL) if result.arm_rows(a)]
    picks = [("base", result.arm_rows(TARGETED)[0])]
    picks += [(a, result.arm_rows(a)[-1]) for a in arms]
    out, seen = [], set()
    for label, row in picks:
        if row["policy"] not in seen:
            seen.add(row["policy"])
            out.append((label, row))
    return out


def coverage_section(result: RefineResult) -> list[Section]:
    """Coverage maps of the base dataset and of each arm's last revision."""
    from dockrl.evaluation.plots.coverage import coverage_counts, coverage_figure
    from dockrl.pipeline.stages.coverage import dataset_state_indices

    figures = []
    for label, row in _before_after(result)[:2]:  # base and the targeted arm's last revision
        index, disc = dataset_state_indices(result.path(row["dataset"]))
        when = "base" if row["iteration"] == 0 else f"{label} iteration {row['iteration']}"
        fig = coverage_figure(
            coverage_counts(index, disc), disc, title=f"{row['revision']} ({when})"
        )
        caption = f"State coverage of dataset {row['revision']} ({when})"
        figures.append(Figure.from_matplotlib(fig, f"coverage-{label}", caption, dpi=72))
    return [Section("State coverage", figures=figures)]


def fields_section(result: RefineResult) -> list[Section]:
    """Receptive fields (Fig. 7) before (base) and after (last of each arm) of one action unit.

    The unit is the base policy's most excited one (largest sum of positive
    weights: the most demonstrated action, ``F`` for forward docking), the
    same in every figure.
    """
    from dockrl.evaluation.plots.receptive_field import plot_receptive_fields
    from dockrl.training.policy import Policy

    figures = []
    picks = _before_after(result)
    base_w = np.asarray(Policy.load(result.path(picks[0][1]["policy"])).weights)
    action = int(np.argmax(np.clip(base_w.reshape(base_w.shape[0], -1), 0, None).sum(axis=1)))
    for label, row in picks:
        policy = Policy.load(result.path(row["policy"]))
        disc = policy.discretizer
        names = list(policy.action_names)
        when = "before" if row["iteration"] == 0 else f"after, {label} iteration {row['iteration']}"
        where = f"policy {row['policy']} trained on {row['revision']}"
        fig = plot_receptive_fields(
            policy.weights,
            disc.shape,
            action,
            names=disc.names,
            action_name=names[action],
            absent_bin=disc.absent_bin,
            title=f"receptive field of {names[action]} ({when})\n{where}",
        )
        caption = f"Receptive field of action {names[action]} ({when}): {where}"
        figures.append(Figure.from_matplotlib(fig, f"receptive-field-{label}", caption))
    return [Section("Receptive fields before and after", figures=figures)]


def sim_report_hooks() -> list[Callable[[RefineResult], Sequence[Section]]]:
    """Coverage map and receptive-field sections for the refine report."""
    return [coverage_section, fields_section]


def run_refine(
    dataset: str | Path,
    env: str,
    out_dir: Path | str,
    config: RefineConfig,
    *,
    hub: Any = None,
    repo: str | None = None,
    activation: str = "gaussian",
    operator: str = "sim",
    perception: str = "analytic",
    workers: int = 1,
    trials: int = 300,
    recordings: Sequence[Path] = (),
    tag_prefix: str = "",
    progress: Callable[[str], None] | None = None,
    executor: str | Executor = "local",
    address: str | None = None,
) -> tuple[RefineResult, ReportPaths]:
    """Run (or with ``recordings`` resume) a refine run and write its report.

    The evaluations of every iteration run on ``executor`` (a name, built for
    the run with ``workers`` / ``address``, or an open
    :class:`~dockrl.executors.Executor`).

    On resume the run's own settings (env, activation, operator, perception,
    trials, repo, tag prefix and the loop config) come from ``DIR/state.json``;
    the arguments given again are ignored.
    """
    from dockrl.datasets.hub import Hub

    out = Path(out_dir)
    if recordings:
        config = load_config(out)
        saved = dict(config.params.get("run", {}))
        env = saved.get("env", env)
        activation = saved.get("activation", activation)
        operator = saved.get("operator", operator)
        perception = saved.get("perception", perception)
        trials = int(saved.get("trials", trials))
        repo = saved.get("repo", repo)
        tag_prefix = saved.get("tag_prefix", tag_prefix)
    hub_obj = hub if isinstance(hub, Hub) else Hub(hub)
    store = HubStore(hub_obj, repo or default_repo(dataset), tag_prefix=tag_prefix)
    run = {
        "env": env,
        "activation": activation,
        "operator": operator,
        "perception": perception,
        "trials": trials,
        "repo": store.repo,
        "tag_prefix": tag_prefix,
    }
    config = replace(config, params={**config.params, "run": run})
    with using_executor(executor, workers=workers, address=address) as ex:
        refiner, workspace = build_sim_refiner(
            env,
            out,
            config,
            store=store,
            activation=activation,
            operator=operator,
            perception=perception,
            workers=workers,
            trials=trials,
            record_perception="rendered" if _has_cameras(dataset, hub_obj) else None,
            executor=ex,
        )
        if progress is not None:
            refiner.progress = progress
        if recordings:
            result = refiner.resume(list(recordings))
        else:
            _check_actions(dataset, hub_obj, env)
            local, spec = store.base(dataset)
            result = refiner.run(local, spec)
    meta = {"dataset": str(dataset), "env": env, "repo": store.repo, "activation": activation}
    paths = write_refine_report(
        result,
        workspace,
        title=f"Incremental refinement: {dataset} ({env}, {activation} activation)",
        metadata=meta,
        extra=sim_report_hooks(),
    )
    return result, paths

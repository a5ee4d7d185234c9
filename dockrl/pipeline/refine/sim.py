"""The refinement loop wired to the real stages (``dockrl refine``).

:func:`build_sim_refiner` builds a :class:`~dockrl.pipeline.refine.loop.Refiner`
whose stages are: ``train`` (:func:`dockrl.pipeline.stages.train.train_policy`),
``evaluate`` (:func:`dockrl.evaluation.rollouts.evaluate_policy` in the
docking simulator, start poses as the scenario's start parameters),
``collect`` (the simulated tele-operator recording MCAP from the requested
starts; ``None`` with ``operator="human"``), ``ingest`` with the base
dataset's topic map, ``discretize`` with its spec, merge, and commits to a
hub (:class:`~dockrl.pipeline.refine.hub_store.HubStore`). :func:`run_refine`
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

from dockrl.datasets.lerobot.sidecar import Sidecar
from dockrl.errors import EvaluationError, PipelineError
from dockrl.evaluation.report import Figure, ReportPaths, Section
from dockrl.executors import Executor, using_executor
from dockrl.io.outputs import refuse_overlap
from dockrl.pipeline.refine.additions import add_demonstrations, summarize_dataset
from dockrl.pipeline.refine.failure_regions import Workspace
from dockrl.pipeline.refine.hub_store import HubStore
from dockrl.pipeline.refine.loop import (
    EpisodeOutcomes,
    EpisodePath,
    RefineConfig,
    Refiner,
    RefineResult,
    RefineStages,
    Request,
    load_config,
)
from dockrl.pipeline.refine.outdir import STATE_FILE, check_out_dir
from dockrl.pipeline.refine.report import write_refine_report
from dockrl.pipeline.refine.starts import poses_to_starts, start_to_pose, start_workspace
from dockrl.progress import Progress, say
from dockrl.training.hyperparameters import TRIALS

#: Who records the requested demonstrations: the simulated tele-operator or a human.
OPERATORS = ("sim", "human")


def _scenario(env: str) -> Any:
    from dockrl.evaluation.tasks.registry import get_task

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
    from dockrl.datasets.lerobot.reader import DatasetReader

    return DatasetReader(reference).sidecar


def _missing(reference: Path, key: str) -> PipelineError:
    msg = f"{reference}: meta/dockrl.json: {key}: missing (the base dataset must come from "
    msg += "dockrl ingest + discretize)"
    return PipelineError(msg)


def ingest_like(recordings: Sequence[Path], reference: Path, out: Path) -> Path:
    """Ingest MCAP ``recordings`` with the topic map stored in ``reference``."""
    from dockrl.datasets.recordings.topic_map import parse_topic_map
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest

    raw = _reference_sidecar(reference).topic_map
    if raw is None:
        raise _missing(reference, "topic_map")
    tmap = parse_topic_map(raw, f"{reference}/meta/dockrl.json: topic_map")
    # the reference's column layout, so that the new episodes append to it
    tmap = replace(tmap, layout=_reference_sidecar(reference).layout)
    report = out.parent / f"{out.name}.ingest-report.json"
    options = IngestOptions(workers=0, report_path=report)
    return Path(ingest(list(recordings), tmap, out, options).output)


def discretize_like(dataset: Path, reference: Path, out: Path) -> Path:
    """Discretize ``dataset`` with the spec stored in ``reference``."""
    from dockrl.pipeline.stages.discretize import discretize_dataset

    bundle = _reference_sidecar(reference).spec
    if bundle is None:
        raise _missing(reference, "spec")
    return Path(discretize_dataset(dataset, out, bundle, coverage=False).output)


def _has_cameras(dataset: str | Path, hub: Any) -> bool:
    """Whether the base dataset has image/video features (recordings need a camera)."""
    from dockrl.datasets.hub.store import resolve_dataset
    from dockrl.datasets.lerobot.reader import DatasetReader

    info = DatasetReader(resolve_dataset(str(dataset), hub=hub)).info
    return any(f.dtype in ("video", "image") for f in info.features.values())


def _check_actions(dataset: str | Path, hub: Any, env: str) -> None:
    """PipelineError before any work when the dataset's actions are not the env's."""
    from dockrl.datasets.hub.store import resolve_dataset
    from dockrl.datasets.lerobot.reader import DatasetReader
    from dockrl.evaluation.envs.docking.robot import ACTIONS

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
    trials: int = TRIALS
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

    def evaluate(
        self, policy: Path, n: int, seed: int, poses: NDArray[np.float64] | None
    ) -> EpisodeOutcomes:
        """Greedy rollouts from ``poses`` (None: random starts drawn from ``seed``).

        Starts come back as start parameters and as poses; every failed
        episode keeps its path, with where the policy's action values were
        all equal (it acted at random there).
        """
        from dockrl.evaluation.rollouts import evaluate_policy
        from dockrl.training.policy import Policy

        pol = Policy.load(policy)
        res = evaluate_policy(
            pol,
            self.env,
            n,
            seed=seed,
            workers=self.workers,
            starts=None if poses is None else poses.tolist(),
            record_trajectories=True,
            env_kwargs={"perception": self.perception},
            executor=self.executor,
        )
        start_poses = np.array([e.start[:3] for e in res.episodes], dtype=np.float64)
        paths = {
            i: _episode_path(pol, e, MARKER_COMPONENTS[self.env])
            for i, e in enumerate(res.episodes)
            if e.outcome != "success"
        }
        return EpisodeOutcomes(
            poses_to_starts(self.scenario, start_poses.reshape(-1, 3)),
            tuple(e.outcome for e in res.episodes),
            tuple(int(e.steps) for e in res.episodes),
            start_poses.reshape(-1, 3),
            paths,
        )

    def collect(self, requests: Sequence[Request], out: Path, seed: int) -> list[tuple[Path, int]]:
        """The simulated tele-operator records one MCAP per request, from its pose.

        A request it fails to demonstrate (3 tries) is left out; each file
        comes with the index of the request it answers.
        """
        from dockrl.pipeline.stages.teleop import record_demonstrations

        if not requests:
            return []
        report = record_demonstrations(
            self.env,
            None,
            out,
            seed=seed,
            perception=self.record_perception or self.perception,
            starts=[(r.pose[0], r.pose[1], r.pose[2]) for r in requests],
            suboptimal_prob=self.operator_noise,
            start_metadata=[{"refine": r.provenance} for r in requests],
        )
        return [(out / str(e["file"]), int(e["start_index"])) for e in report.episodes if e["file"]]

    def to_pose(self, starts: NDArray[np.float64]) -> NDArray[np.float64]:
        """Start parameters (n, 3) -> poses (x, y, yaw)."""
        rows = [start_to_pose(self.scenario, s) for s in np.asarray(starts).tolist()]
        return np.array(rows, dtype=np.float64).reshape(-1, 3)

    def to_start(self, poses: NDArray[np.float64]) -> NDArray[np.float64]:
        """Poses (n, 3) -> start parameters."""
        return poses_to_starts(self.scenario, poses)

    def describe(self, request: Request, path: EpisodePath | None, stem: Path) -> dict[str, Any]:
        """Request-file fields of a take-over: the perceived state, named, and a
        Fig. 8-style picture of the failed path up to the take-over pose."""
        prov = request.provenance
        if path is None or "step" not in prov:
            return {}
        names = _state_names(self.env)
        perceived = prov.get("perceived_state") or []
        picture = takeover_picture(self.env, path, int(prov["step"]), stem.with_suffix(".png"))
        return {
            "perceived_state": dict(zip(names, perceived, strict=False)),
            "picture": picture.name,
        }


def takeover_picture(env: str, path: EpisodePath, step: int, png: Path) -> Path:
    """Fig. 8 of a failed evaluation episode up to the take-over pose (``png``)."""
    from dockrl.evaluation.rollouts import EpisodeRecord
    from dockrl.evaluation.tasks.registry import get_task
    from dockrl.pipeline.stages.evaluate import plot_episode

    nan_free = [[None if np.isnan(v) else float(v) for v in row] for row in path.perceived]
    record = EpisodeRecord(
        index=0,
        seed=0,
        outcome="aborted",
        steps=step,
        start=path.poses[0].tolist(),
        true_poses=path.poses[: step + 1].tolist(),
        perceived=nan_free[: step + 1],
        actions=list(path.actions[:step]),
    )
    title = (
        f"take over here: step {step} of a failed episode ({path.steps} steps)\n"
        "red: true path, blue: perceived; the last pose is where to start"
    )
    return plot_episode(record, get_task(env).gym_id, png, title=title)


def _state_names(env: str) -> tuple[str, ...]:
    from dockrl.evaluation.tasks.registry import get_task

    return tuple(get_task(env).state_names)


#: ``--env`` -> how many leading state components come from the landmarks (the
#: backward state's last one is the head pan, always read).
MARKER_COMPONENTS: dict[str, int] = {"dock-forward": 3, "dock-backward": 2}


def _episode_path(policy: Any, episode: Any, markers: int) -> EpisodePath:
    """The path of an evaluated episode: where all action values were equal, and
    where no landmark was seen (the first ``markers`` state components all absent)."""
    perceived = np.array(
        [[np.nan if v is None else v for v in row] for row in episode.perceived], dtype=np.float64
    )
    unlearnt = []
    for state in perceived:
        q = np.asarray(policy.q_values(state), dtype=np.float64)
        unlearnt.append(bool(np.all(q == q[0])))
    # no landmark seen: every marker component absent (backward: both sizes; the
    # head pan is always read)
    lost = tuple(bool(np.isnan(row[:markers]).all()) for row in perceived)
    return EpisodePath(
        np.asarray(episode.true_poses, dtype=np.float64),
        perceived,
        tuple(episode.actions),
        tuple(unlearnt),
        lost,
    )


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
    trials: int = TRIALS,
    record_perception: str | None = None,
    executor: Executor | None = None,
) -> tuple[Refiner, Workspace]:
    """A refiner over the docking simulator (see the module docstring)."""
    if operator not in OPERATORS:
        msg = f"operator: {operator}: expected one of {list(OPERATORS)}"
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
        merge=add_demonstrations,
        summarize=summarize_dataset,
        commit=store.commit,
        workspace=workspace,
        collect=sim.collect if operator == "sim" else None,
        to_pose=sim.to_pose,
        to_start=sim.to_start,
        pose_names=("x", "y", "yaw"),
        describe=sim.describe,
    )
    return Refiner(stages, config, out_dir), workspace


# --- report hooks ---------------------------------------------------------------
def _before_after(result: RefineResult) -> list[tuple[str, dict[str, Any]]]:
    """(label, row) of the base and the last iteration of each arm, without repeats."""
    arms = result.arms
    picks = [("base", result.arm_rows(arms[0])[0])]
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
    for label, row in _before_after(result):
        index, disc = dataset_state_indices(result.path(row["dataset"]))
        when = "base" if row["iteration"] == 0 else f"{label} iteration {row['iteration']}"
        fig = coverage_figure(
            coverage_counts(index, disc), disc, title=f"{row['revision']} ({when})"
        )
        caption = (
            f"State coverage of dataset {row['revision']} ({when}): "
            f"{row['coverage']:.1%} of the states visited"
        )
        figures.append(Figure.from_matplotlib(fig, f"coverage-{label}", caption, dpi=72))
    return [Section("State coverage before and after", figures=figures)]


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


def takeover_section(result: RefineResult) -> list[Section]:
    """The take-over poses of every iteration on the workspace (top view, with the markers)."""
    from dockrl.evaluation.tasks.registry import get_task
    from dockrl.pipeline.refine.report import takeover_figure

    fig = takeover_figure(result, get_task("dock-forward").landmarks)
    return [] if fig is None else [Section("Take-over poses", figures=[fig])]


def sim_report_hooks() -> list[Callable[[RefineResult], Sequence[Section]]]:
    """Coverage map and receptive-field sections for the refine report."""
    return [takeover_section, coverage_section, fields_section]


def _check_out(out: Path, overwrite: bool, dataset: Path, hub_root: Path) -> None:
    """:func:`check_out_dir`, and ``overwrite`` must not delete the dataset or the hub."""
    check_out_dir(out, overwrite)
    if not overwrite or not out.exists():
        return
    where = out.resolve()
    for what, path in (("dataset", dataset), ("hub", hub_root)):
        if path.exists() and where in (path.resolve(), *path.resolve().parents):
            msg = f"{out}: overwrite=True would delete the {what} {path} (it is inside)"
            raise PipelineError(msg)
    refuse_overlap(out, [dataset, hub_root])  # nor the current directory, / or home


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
    trials: int = TRIALS,
    recordings: Sequence[Path] = (),
    tag_prefix: str = "",
    progress: Progress | None = None,
    executor: str | Executor = "local",
    address: str | None = None,
    overwrite: bool = False,
) -> tuple[RefineResult, ReportPaths]:
    """Run (or with ``recordings`` resume) a refine run and write its report.

    ``out_dir`` holding a refine run continues it; any other non-empty
    ``out_dir`` is refused before any work unless ``overwrite``, which
    replaces it (a refine run too) by a new run.

    The evaluations of every iteration run on ``executor`` (a name, built for
    the run with ``workers`` / ``address``, or an open
    :class:`~dockrl.executors.Executor`).

    On resume the run's own settings (env, activation, operator, perception,
    trials, repo, tag prefix and the loop config) come from ``DIR/state.json``;
    the arguments given again are ignored. A new run whose branches or tags
    (``<tag_prefix>refine-<arm>``, ``<tag_prefix><arm>-iteration-<k>``) already
    exist in ``repo`` from an earlier run takes the first free
    ``<tag_prefix>run<k>-`` instead (:meth:`HubStore.claim_prefix`).
    """
    from dockrl.datasets.hub.store import Hub

    out = Path(out_dir)
    if recordings and overwrite:
        msg = "recordings and overwrite=True: give one of them (overwrite starts a new run)"
        raise PipelineError(msg)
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
    fresh = not recordings and (overwrite or not (out / STATE_FILE).is_file())
    if not recordings:
        _check_out(out, overwrite, Path(str(dataset)).expanduser(), hub_obj.root)
        if not fresh:  # continuing an interrupted run: under the names it chose
            tag_prefix = load_config(out).params.get("run", {}).get("tag_prefix", tag_prefix)
    store = HubStore(hub_obj, repo or default_repo(dataset), tag_prefix=tag_prefix)
    if fresh and store.claim_prefix(config.arms) != tag_prefix:
        tag_prefix = store.tag_prefix
        say(
            progress,
            "refine",
            f"{store.repo}: earlier refine runs there; this one's tags "
            f"and branches start with {tag_prefix!r}",
        )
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
        refiner.progress = progress
        if recordings:
            result = refiner.resume(list(recordings))
        else:
            _check_actions(dataset, hub_obj, env)
            local, spec = store.base(dataset)
            result = refiner.run(local, spec, overwrite=overwrite)
    meta = {"dataset": str(dataset), "env": env, "repo": store.repo, "activation": activation}
    paths = write_refine_report(
        result,
        workspace,
        title=f"Incremental refinement: {dataset} ({env}, {activation} activation)",
        metadata=meta,
        extra=sim_report_hooks(),
    )
    return result, paths

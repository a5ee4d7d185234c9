"""The real stages every refine run shares, and the one factory of its stages.

Whatever evaluates the policy (the docking simulator, a task file's env, runs
recorded on a robot) and whoever records the demonstrations, the data side of
a refine run is the same: :func:`train_stage` (supervised SARSA, the same as
``dockrl train``), :func:`ingest_like` (the base dataset's topic map and
column layout), :func:`discretize_like` (its spec),
:func:`~dockrl.pipeline.refine.additions.add_demonstrations`,
:func:`~dockrl.pipeline.refine.additions.summarize_dataset` and the commits
of a :class:`~dockrl.pipeline.refine.hub_store.HubStore`.
:func:`wire_stages` builds the loop's
:class:`~dockrl.pipeline.refine.loop.RefineStages` from them and what an
operator supplies (``evaluate``, ``collect``, the pose maps, ``describe``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.datasets.lerobot.sidecar import Sidecar
from dockrl.errors import PipelineError
from dockrl.pipeline.refine.additions import add_demonstrations, summarize_dataset
from dockrl.pipeline.refine.failure_regions import Workspace
from dockrl.pipeline.refine.hub_store import HubStore
from dockrl.pipeline.refine.loop import Collect, EpisodeOutcomes, RefineStages
from dockrl.pipeline.refine.requests import Describe
from dockrl.pipeline.refine.strategies import PoseMap, identity

#: (policy_dir, n_episodes, seed, held-out poses or None) -> outcomes
Evaluate = Callable[[Path, int, int, NDArray[np.float64] | None], EpisodeOutcomes]


def train_stage(activation: str, trials: int) -> Callable[[Path, Path, int], Path]:
    """``train(dataset, out, seed) -> policy dir``: supervised SARSA with ``activation``
    over ``trials`` replay trials (fit and save, without ``train_policy``'s
    ``fields.png``: the report draws the fields it needs)."""

    def train(dataset: Path, out: Path, seed: int) -> Path:
        from dockrl.pipeline.stages.train import TrainConfig, fit_policy, load_training_data

        cfg = TrainConfig(activation=activation, trials=trials, seed=seed)
        return Path(fit_policy(load_training_data(dataset), cfg).save(out))

    return train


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


def wire_stages(
    store: HubStore,
    workspace: Workspace,
    *,
    train: Callable[[Path, Path, int], Path],
    evaluate: Evaluate,
    collect: Collect | None = None,
    to_pose: PoseMap = identity,
    to_start: PoseMap = identity,
    pose_names: tuple[str, ...] | None = None,
    describe: Describe | None = None,
    takeover_prefix: bool = False,
) -> RefineStages:
    """The loop's stages: the shared data stages (see the module docstring, commits to
    ``store``) and the operator's own (``collect=None``: a human records)."""
    return RefineStages(
        train=train,
        evaluate=evaluate,
        ingest=ingest_like,
        discretize=discretize_like,
        merge=add_demonstrations,
        summarize=summarize_dataset,
        commit=store.commit,
        workspace=workspace,
        collect=collect,
        to_pose=to_pose,
        to_start=to_start,
        pose_names=pose_names,
        describe=describe,
        takeover_prefix=takeover_prefix,
    )


def unlearnt_flags(policy: Any, perceived: NDArray[np.float64]) -> tuple[bool, ...]:
    """Per state of a path: whether all of ``policy``'s action values are equal there
    (unlearnt: it acted at random)."""
    unlearnt = []
    for state in perceived:
        q = np.asarray(policy.q_values(state), dtype=np.float64)
        unlearnt.append(bool(np.all(q == q[0])))
    return tuple(unlearnt)

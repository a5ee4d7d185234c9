"""The ``train`` stage: a discretized LeRobot dataset -> a policy directory.

Reads ``observation.state_bins``, ``action_index`` and ``next.reward`` per
episode, the discretizer spec (the sidecar's ``spec``) and the
action names (its action map, else the ``action``
feature's names), trains supervised SARSA (single or Gaussian activation),
SARSA(λ) or the tabular behaviour-cloning baseline, and writes the policy
(``config.json`` + ``weights.npz``) and ``fields.png`` (the receptive field
of the most demonstrated action, Fig. 7 style) into ``out``.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dockrl.datasets.lerobot.layout import label_names
from dockrl.datasets.lerobot.sidecar import Sidecar
from dockrl.errors import DockrlError, TrainingError
from dockrl.io.outputs import refuse_existing
from dockrl.progress import Progress, Tally
from dockrl.training.activation import Activation, GaussianActivation, SingleActivation
from dockrl.training.baselines import TabularBC
from dockrl.training.demos import Demonstration
from dockrl.training.hyperparameters import BETA, EPSILON, GAMMA, LAMBDA, RADIUS, SIGMA, TRIALS
from dockrl.training.policy import Policy
from dockrl.training.sarsa import SupervisedSarsa
from dockrl.training.sarsa_lambda import SarsaLambda

COLUMNS = ("episode_index", "observation.state_bins", "action_index", "next.reward")
FIELDS_PNG = "fields.png"


@dataclass(frozen=True)
class TrainConfig:
    """Hyperparameters of one training run (paper defaults)."""

    algorithm: str = "sarsa"  # sarsa | sarsa-lambda | bc
    activation: str = "gaussian"  # gaussian | single
    sigma: float | tuple[float, ...] = SIGMA
    radius: float | None = RADIUS
    trials: int = TRIALS
    order: str = "cyclic"  # cyclic | shuffled
    seed: int | None = None
    gamma: float = GAMMA
    epsilon: float = EPSILON
    beta: float = BETA
    lam: float = LAMBDA
    exclude_augmented: bool = False


@dataclass
class TrainingData:
    """Demonstrations of a dataset with its discretizer spec and action names."""

    demos: list[Demonstration]
    discretizer_spec: dict[str, Any]
    shape: tuple[int, ...]
    absent_bin: tuple[int | None, ...]
    names: tuple[str, ...]
    action_names: list[str]
    source: dict[str, Any] = field(default_factory=dict)


@dataclass
class TrainResult:
    """What :func:`train_policy` wrote: the policy (in ``output``) and what it was fit on."""

    policy: Policy
    output: Path  # the policy directory
    fields_png: Path | None
    frames: int
    episodes: int

    @property
    def summary(self) -> dict[str, Any]:
        return {
            "algorithm": self.policy.algorithm,
            "activation": self.policy.training.get("activation"),
            "episodes": self.episodes,
            "frames": self.frames,
        }


def _action_names(reader: Any, sidecar: Sidecar, root: Path) -> list[str]:
    names: Any = sidecar.action_names
    if not names:
        names = label_names(reader.info.features)
    if not names or not all(isinstance(n, str) for n in names):
        msg = f"{root}: meta/dockrl.json: actions: missing (list of action names)"
        raise TrainingError(msg)
    return list(names)


def load_training_data(root: str | Path, *, include_augmented: bool = True) -> TrainingData:
    """Demonstrations and metadata of a discretized dataset (see module doc); without
    ``include_augmented`` the episodes made by augmentation are left out."""
    from dockrl.datasets.lerobot.reader import DatasetReader

    root = Path(root)
    reader = DatasetReader(root)
    try:
        sidecar = reader.sidecar
    except DockrlError as err:
        raise TrainingError(str(err)) from err
    from dockrl.pipeline.stages.binding import require_discretized

    disc = require_discretized(reader, ("observation.state_bins", "action_index")).discretizer
    spec = disc.to_dict()
    missing = [c for c in COLUMNS if c not in reader.features]
    if missing:
        msg = f"{root}: {missing[0]}: column missing"
        raise TrainingError(msg)
    from dockrl.pipeline.stages.discretize import load_demonstration_arrays

    # the one reader of demonstrations (frames in frame_index order, parquet only)
    demos = load_demonstration_arrays(reader, include_augmented=include_augmented)
    if not demos:
        msg = f"{root}: episodes: no frames left to train on"
        raise TrainingError(msg)
    ep = np.concatenate([np.full(len(d.actions), d.episode_index, np.int64) for d in demos])
    bins = np.concatenate([d.bins for d in demos]).astype(np.int64)
    actions = np.concatenate([d.actions for d in demos]).astype(np.int64)
    rewards = np.concatenate([d.rewards for d in demos]).astype(np.float64)
    digest = hashlib.sha256()
    for arr in (ep, bins, actions, rewards):
        digest.update(np.ascontiguousarray(arr).tobytes())
    digest.update(json.dumps(spec, sort_keys=True).encode())
    source: dict[str, Any] = {
        "dataset": str(root),
        "content_hash": "sha256:" + digest.hexdigest(),
        "episodes": [d.episode_index for d in demos],
        "frames": len(ep),
        "exclude_augmented": not include_augmented,
    }
    if sidecar.task is not None:  # the task travels on: evaluate/refine default to it
        source["task"] = dict(sidecar.task)
    lineage = sidecar.lineage
    if lineage is not None and lineage.get("revision"):
        source["revision"] = lineage["revision"]
    return TrainingData(
        demos, dict(spec), disc.shape, disc.absent_bin, disc.names,
        _action_names(reader, sidecar, root), source,
    )  # fmt: skip


def _single(shape: tuple[int, ...], cfg: TrainConfig, absent: Sequence[int | None]) -> Activation:
    return SingleActivation(shape)


def _gaussian(shape: tuple[int, ...], cfg: TrainConfig, absent: Sequence[int | None]) -> Activation:
    return GaussianActivation(shape, cfg.sigma, cfg.radius, absent)


#: activation name -> builder
ACTIVATIONS: dict[str, Callable[[tuple[int, ...], TrainConfig, Sequence[int | None]], Activation]]
ACTIVATIONS = {"single": _single, "gaussian": _gaussian}


def _fit_sarsa(data: TrainingData, cfg: TrainConfig, act: Activation, cb: Any) -> Any:
    m = SupervisedSarsa(act.n_states, len(data.action_names), act, cfg.gamma, cfg.epsilon, cfg.beta)
    m.fit(data.demos, cfg.trials, cfg.order, cfg.seed, cb)
    return m


def _fit_sarsa_lambda(data: TrainingData, cfg: TrainConfig, act: Activation, cb: Any) -> Any:
    m = SarsaLambda(
        act.n_states, len(data.action_names), act, cfg.gamma, cfg.epsilon, cfg.beta, lam=cfg.lam
    )
    m.fit(data.demos, cfg.trials, cfg.order, cfg.seed, cb)
    return m


def _fit_bc(data: TrainingData, cfg: TrainConfig, act: Activation, cb: Any) -> Any:
    m = TabularBC(data.shape, len(data.action_names)).fit(data.demos)
    if cb is not None:
        cb(1, 1)
    return m


#: algorithm name -> trainer
ALGORITHMS = {"sarsa": _fit_sarsa, "sarsa-lambda": _fit_sarsa_lambda, "bc": _fit_bc}


def fit_policy(data: TrainingData, cfg: TrainConfig, progress: Progress | None = None) -> Policy:
    """Train on loaded data; returns the (unsaved) policy.

    ``progress`` gets a ``("train", "trials")`` event after every trial.
    """
    trainer = ALGORITHMS.get(cfg.algorithm)
    if trainer is None:
        msg = f"train: algorithm: expected one of {sorted(ALGORITHMS)}, got {cfg.algorithm!r}"
        raise TrainingError(msg)
    builder = ACTIVATIONS.get(cfg.activation)
    if builder is None:
        msg = f"train: activation: expected one of {sorted(ACTIVATIONS)}, got {cfg.activation!r}"
        raise TrainingError(msg)
    act = builder(data.shape, cfg, data.absent_bin)
    trials = Tally(progress, "train", "trials", total=cfg.trials if cfg.algorithm != "bc" else 1)

    def after_trial(done: int, total: int) -> None:  # the learners' (trial, trials) hook
        trials.advance(done - trials.done, message=f"trial {done} of {total}")

    model = trainer(data, cfg, act, after_trial if progress is not None else None)
    training = {k: v for k, v in asdict(cfg).items() if k not in ("gamma", "epsilon", "beta")}
    training["frames"] = sum(len(d) for d in data.demos)
    training["episodes"] = len(data.demos)
    return Policy(model, data.discretizer_spec, data.action_names, training, data.source)


def write_fields_png(policy: Policy, data: TrainingData, out: Path) -> Path | None:
    """Fig. 7-style receptive field of the most demonstrated action (None for 1-D states)."""
    from dockrl.datasets.spec.discretizer import Discretizer
    from dockrl.evaluation.plots.receptive_field import default_fixed_bins, plot_receptive_fields

    if len(data.shape) < 2:
        return None
    fixed_bins: list[int] | None = None
    labels: list[str] | None = None
    if len(data.shape) >= 3:  # panels at fixed values of the third variable, labelled
        fixed_bins = default_fixed_bins(data.shape[2], data.absent_bin[2])
        disc = Discretizer.from_dict(data.discretizer_spec)
        probe = np.zeros((len(fixed_bins), len(data.shape)), dtype=np.int64)
        probe[:, 2] = fixed_bins
        labels = [f"{0.0 if abs(v) < 1e-9 else v:.3g}" for v in disc.centers(probe)[:, 2]]
    counts = np.bincount(
        np.concatenate([d.actions for d in data.demos]), minlength=len(data.action_names)
    )
    action = int(np.argmax(counts))
    path = out / FIELDS_PNG
    plot_receptive_fields(
        policy.weights, data.shape, action, names=data.names,
        action_name=data.action_names[action], absent_bin=data.absent_bin,
        fixed_bins=fixed_bins, fixed_labels=labels,
        title=f"{policy.algorithm} ({policy.training.get('activation')}): "
        f"receptive field of {data.action_names[action]}",
        out=path,
    )  # fmt: skip
    return path


def train_policy(
    dataset: str | Path,
    out: str | Path,
    cfg: TrainConfig | None = None,
    *,
    progress: Progress | None = None,
    overwrite: bool = False,
) -> TrainResult:
    """Train on a discretized dataset and write the policy and ``fields.png`` to ``out``.

    A non-empty ``out`` is refused before training unless ``overwrite``, and an
    ``out`` that contains ``dataset`` always (:func:`~dockrl.io.outputs.refuse_existing`).
    """
    cfg = cfg or TrainConfig()
    refuse_existing(out, overwrite, inputs=[dataset])
    data = load_training_data(dataset, include_augmented=not cfg.exclude_augmented)
    policy = fit_policy(data, cfg, progress)
    out_dir = policy.save(out, overwrite=overwrite)
    png = write_fields_png(policy, data, out_dir)
    frames = sum(len(d) for d in data.demos)
    return TrainResult(policy, out_dir, png, frames, len(data.demos))

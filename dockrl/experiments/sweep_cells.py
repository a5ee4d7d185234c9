"""What one cell of a sweep runs: an experiment kind, its parameters and a seed.

Kinds (:data:`CELL_KINDS`; ``[sweep] experiment = ...``):

- ``docking``: the Tables 2-3 protocol for one setting -- ``demos``
  simulated tele-operated demonstrations (MCAP -> ingest -> discretize),
  supervised SARSA (``activation``, ``sigma`` in cells, ``trials``), then
  ``episodes`` test starts with the perception noise scaled by
  ``perception_noise`` (1 = the simulator's default, 0 = none), through the
  ``test_perception`` mode (``analytic``, or ``rendered``: the camera + ArUco;
  the demonstrations are always recorded with the analytic perception, so a
  rendered cell tests the same policy as its analytic twin). The station's
  marker geometry ``marker_size`` / ``marker_spacing`` / ``marker_offset_y``
  (m; the docking envs' parameters, defaults the simulator's station) holds for
  the demonstrations and the tests. Metrics: success / false positive /
  aborted rates, mean steps on success (None without a success).
- ``task``: the same protocol on a task file (docs/tasks.md): ``task`` (the
  file), ``spec`` (a spec TOML or preset), ``demos`` from the file's operator,
  ``activation`` / ``sigma`` / ``gamma`` / ``trials``, ``episodes`` in envs
  built from the file. Metrics: success / false positive / aborted rates,
  mean steps on success.
- ``refine``: one seed of :class:`~dockrl.experiments.refine_runs.RefineExperiment`
  (parameters: its fields). Metrics: final success, false positives and
  demonstrations to the target per arm, the paired difference to random.

A cell is a pure function of ``(kind, params, seed)``: the seed alone
decides the demonstrations, the training order and the test starts, so a
cell gives the same metrics on any executor and in any order.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dockrl.errors import ConfigError, EvaluationError
from dockrl.evaluation.envs.docking.scenario import DEFAULT_GEOMETRY, GEOMETRY_KEYS, StationGeometry


@dataclass(frozen=True)
class Cell:
    """One experiment of a sweep: ``kind`` with ``params`` and its own ``seed``."""

    kind: str
    params: dict[str, Any]
    seed: int


DOCKING_DEFAULTS: dict[str, Any] = {
    "env": "dock-forward",
    "demos": 9,
    "activation": "gaussian",
    "sigma": 0.85,
    "trials": 300,
    "episodes": 200,
    "perception_noise": 1.0,
    "operator_noise": 0.1,
    "test_perception": "analytic",
    "marker_size": DEFAULT_GEOMETRY.marker_size,
    "marker_spacing": DEFAULT_GEOMETRY.marker_spacing,
    "marker_offset_y": DEFAULT_GEOMETRY.marker_offset_y,
}


def _geometry(p: dict[str, Any]) -> dict[str, float]:
    """The cell's marker geometry kwargs, empty at the default station (so a default
    cell runs exactly as before the geometry was a parameter)."""
    values = {k: p[k] for k in GEOMETRY_KEYS}
    try:
        geometry = StationGeometry(**values)
    except EvaluationError as err:
        msg = f"sweep: docking: {err}"
        raise ConfigError(msg) from err
    return {} if geometry.is_default else {k: float(v) for k, v in values.items()}


def _merge(kind: str, defaults: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
    unknown = sorted(set(params) - set(defaults))
    if unknown:
        msg = f"sweep: {kind}: {unknown[0]}: unknown parameter (known: {', '.join(defaults)})"
        raise ConfigError(msg)
    return {**defaults, **params}


def _scaled_noise(scale: float) -> dict[str, float]:
    from dockrl.evaluation.envs.docking.perception import PerceptionNoise

    base = PerceptionNoise()
    out = {k: float(v) * scale for k, v in base.to_dict().items()}
    out["miss_prob"] = min(1.0, out["miss_prob"])
    return out


def docking_cell(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """The ``docking`` kind (see the module docstring)."""
    p = _merge("docking", DOCKING_DEFAULTS, params)
    from dockrl.evaluation.rollouts import evaluate_policy
    from dockrl.pipeline.stages.discretize import discretize_dataset
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest
    from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations
    from dockrl.pipeline.stages.train import TrainConfig, fit_policy, load_training_data

    env = str(p["env"])
    geometry = _geometry(p)
    test_perception = str(p["test_perception"])
    if test_perception not in ("analytic", "rendered"):
        msg = (
            "sweep: docking: test_perception: expected analytic or rendered, "
            f"got {test_perception!r}"
        )
        raise ConfigError(msg)
    teleop_seed, train_seed, test_seed = (
        int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(3)
    )
    with tempfile.TemporaryDirectory(prefix="dockrl-cell-") as tmp:
        root = Path(tmp)
        options = TeleopOptions(
            n_episodes=int(p["demos"]), seed=teleop_seed, until_kept=True,
            suboptimal_prob=float(p["operator_noise"]), geometry=geometry or None,
        )  # fmt: skip
        rep = record_demonstrations(env, root / "mcap", options)
        ingest(rep.files, rep.topic_map, root / "raw", IngestOptions(workers=0))
        discretize_dataset(root / "raw", root / "discrete", env, coverage=False)
        cfg = TrainConfig(
            activation=str(p["activation"]),
            sigma=float(p["sigma"]),
            trials=int(p["trials"]),
            seed=train_seed,
        )
        policy = fit_policy(load_training_data(root / "discrete"), cfg)
    noise = float(p["perception_noise"])
    env_kwargs: dict[str, Any] = {"perception": test_perception, **geometry}
    if noise != 1.0:
        env_kwargs["perception_noise"] = _scaled_noise(noise) if noise > 0 else False
    res = evaluate_policy(
        policy,
        env,
        int(p["episodes"]),
        seed=test_seed,
        record_trajectories=False,
        env_kwargs=env_kwargs,
    )
    return _outcome_row(res, rep.kept)


def _outcome_row(res: Any, demos_kept: int) -> dict[str, Any]:
    """A docking or task cell's figures: outcome rates, mean steps on success (None
    without a success), the demonstrations kept and the episodes evaluated."""
    from dockrl.evaluation.metrics import step_stats

    n = res.n_episodes
    steps = step_stats(res.success_steps).mean
    return {
        "success": res.count("success") / n,
        "false_positive": res.count("false_positive") / n,
        "aborted": res.count("aborted") / n,
        "mean_steps_success": None if math.isnan(steps) else steps,
        "demos_kept": demos_kept,
        "episodes": n,
    }


TASK_DEFAULTS: dict[str, Any] = {
    "task": "",
    "spec": "",
    "demos": 10,
    "activation": "gaussian",
    "sigma": 0.85,
    "gamma": 0.65,
    "trials": 300,
    "episodes": 200,
    "operator_noise": 0.0,
}


def task_cell(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """The ``task`` kind (see the module docstring)."""
    p = _merge("task", TASK_DEFAULTS, params)
    for key in ("task", "spec"):
        if not p[key]:
            msg = f"sweep: task: {key}: required (a file path)"
            raise ConfigError(msg)
    from dockrl.evaluation.rollouts import evaluate_policy
    from dockrl.evaluation.tasks.registry import resolve_task
    from dockrl.pipeline.stages.discretize import discretize_dataset
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest
    from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations
    from dockrl.pipeline.stages.train import TrainConfig, fit_policy, load_training_data

    task = resolve_task(str(p["task"]))
    teleop_seed, train_seed, test_seed = (
        int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(3)
    )
    with tempfile.TemporaryDirectory(prefix="dockrl-cell-") as tmp:
        root = Path(tmp)
        options = TeleopOptions(
            n_episodes=int(p["demos"]), seed=teleop_seed, until_kept=True,
            suboptimal_prob=float(p["operator_noise"]),
        )  # fmt: skip
        rep = record_demonstrations(task, root / "mcap", options)
        ingest([root / "mcap"], rep.topic_map, root / "raw", IngestOptions(workers=0))
        discretize_dataset(root / "raw", root / "discrete", str(p["spec"]), coverage=False)
        cfg = TrainConfig(
            activation=str(p["activation"]),
            sigma=float(p["sigma"]),
            gamma=float(p["gamma"]),
            trials=int(p["trials"]),
            seed=train_seed,
        )
        policy = fit_policy(load_training_data(root / "discrete"), cfg)
    res = evaluate_policy(
        policy, task.entry_point, int(p["episodes"]), seed=test_seed, record_trajectories=False
    )
    return _outcome_row(res, rep.kept)


def refine_cell(params: dict[str, Any], seed: int) -> dict[str, Any]:
    """The ``refine`` kind: one seed of a refine experiment."""
    from dockrl.experiments.refine_runs import RefineExperiment, run_refine_seed

    known = {f.name for f in dataclasses.fields(RefineExperiment)} - {"extra"}
    defaults = {k: v for k, v in RefineExperiment().to_dict().items() if k in known}
    p = _merge("refine", defaults, params)
    exp = RefineExperiment(**{**p, "arms": tuple(p["arms"]), "cells": tuple(p["cells"])})
    run = run_refine_seed(exp, seed)
    out: dict[str, Any] = {}
    control = run["arms"].get("random")
    for arm, a in run["arms"].items():
        out[f"{arm}.final_success"] = a["success"][-1]
        out[f"{arm}.final_false_positive"] = a["false_positive"][-1]
        out[f"{arm}.demos_to_target"] = a["demos_to_target"]
        if control is not None and arm != "random":
            from dockrl.evaluation.metrics import paired_difference

            d = paired_difference(
                [o == "success" for o in a["final_outcomes"]],
                [o == "success" for o in control["final_outcomes"]],
            )
            out[f"{arm}.diff_vs_random"] = d.diff
    return out


#: kind -> cell(params, seed) -> metrics
CELL_KINDS: dict[str, Callable[[dict[str, Any], int], dict[str, Any]]] = {
    "docking": docking_cell,
    "task": task_cell,
    "refine": refine_cell,
}


def run_cell(cell: Cell) -> dict[str, Any]:
    """The metrics of one cell (module level: runs on any executor)."""
    fn = CELL_KINDS.get(cell.kind)
    if fn is None:
        msg = f"sweep: experiment: {cell.kind!r}: unknown kind (known: {', '.join(CELL_KINDS)})"
        raise ConfigError(msg)
    return fn(dict(cell.params), int(cell.seed))

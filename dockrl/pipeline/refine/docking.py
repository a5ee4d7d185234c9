"""The refine loop's stages on the docking simulator, for the simulated and the human operator.

:class:`DockingStages` evaluates in the docking simulator
(:func:`dockrl.evaluation.rollouts.evaluate_policy`, start poses as the
scenario's start parameters; every failed episode keeps its path, with where
the policy's action values were all equal and where no landmark was seen),
records with the simulated tele-operator (MCAP from the requested starts)
and, for a human operator, describes a take-over request (the perceived
state, named, and :func:`takeover_picture`, a Fig. 8 of the failed path).
:func:`build_docking_refiner` wires them with the shared data stages
(:func:`~dockrl.pipeline.refine.wiring.wire_stages`); the front door is
:func:`dockrl.pipeline.refine.docking_run.run_refine`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.executors import Executor
from dockrl.pipeline.refine.failure_regions import Workspace
from dockrl.pipeline.refine.hub_store import HubStore
from dockrl.pipeline.refine.loop import (
    EpisodeOutcomes,
    EpisodePath,
    RefineConfig,
    Refiner,
    Request,
)
from dockrl.pipeline.refine.options import RefineOptions
from dockrl.pipeline.refine.starts import poses_to_starts, start_to_pose, start_workspace
from dockrl.pipeline.refine.wiring import train_stage, unlearnt_flags, wire_stages
from dockrl.training.hyperparameters import TRIALS


@dataclass
class DockingStages:
    """The docking simulator's stages of the loop (one process; episodes on ``executor``)."""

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
        return train_stage(self.activation, self.trials)(dataset, out, seed)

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
        from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations

        if not requests:
            return []
        options = TeleopOptions(
            seed=seed,
            perception=self.record_perception or self.perception,
            starts=[(r.pose[0], r.pose[1], r.pose[2]) for r in requests],
            suboptimal_prob=self.operator_noise,
            start_metadata=[{"refine": r.provenance} for r in requests],
        )
        report = record_demonstrations(self.env, out, options)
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
    # no landmark seen: every marker component absent (backward: both sizes; the
    # head pan is always read)
    lost = tuple(bool(np.isnan(row[:markers]).all()) for row in perceived)
    return EpisodePath(
        np.asarray(episode.true_poses, dtype=np.float64),
        perceived,
        tuple(episode.actions),
        unlearnt_flags(policy, perceived),
        lost,
    )


def build_docking_refiner(
    options: RefineOptions,
    out_dir: Path | str,
    config: RefineConfig,
    store: HubStore,
    *,
    record_perception: str | None = None,
    executor: Executor | None = None,
) -> tuple[Refiner, Workspace]:
    """A refiner over the docking simulator of ``options.env`` (see the module docstring);
    the simulated operator records with ``record_perception`` (None: the evaluation's)."""
    o = options
    sim = DockingStages(o.env, o.scenario, o.activation, o.trials, o.perception, o.workers,
                        record_perception=record_perception, executor=executor)  # fmt: skip
    workspace = start_workspace(sim.scenario)
    stages = wire_stages(
        store,
        workspace,
        train=sim.train,
        evaluate=sim.evaluate,
        collect=sim.collect if o.operator == "sim" else None,
        to_pose=sim.to_pose,
        to_start=sim.to_start,
        pose_names=("x", "y", "yaw"),
        describe=sim.describe,
    )
    return Refiner(stages, config, out_dir), workspace

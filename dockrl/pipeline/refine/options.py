"""The options of a refine run: the loop's and those of each kind of run.

Each is a frozen dataclass validated once, on construction (one
:class:`~dockrl.errors.PipelineError` line naming the field, ``refine: <field>: ...``);
the CLI and ``dockrl run`` build them and the front doors take them:

- :class:`RefineConfig`: the loop's parameters (iterations, demonstrations,
  evaluation starts, target, arms, ...), kept in ``state.json`` and compared
  when a run continues;
- :class:`RunSettings`: what every refine run trains with and where it
  commits (``activation``, ``trials``, ``repo``, ``tag_prefix``);
- :class:`RefineOptions` (:func:`~dockrl.pipeline.refine.docking_run.run_refine`):
  the docking simulator ``env``, who records (``operator``), the evaluation's
  ``perception``, and where the episodes run (``workers``, ``executor``,
  ``address``);
- :class:`TaskRefineOptions` (:func:`~dockrl.pipeline.refine.task.run_task_refine`):
  the task, its operator's noise, ``workers`` and ``executor``.

(A robot run's are :class:`~dockrl.pipeline.refine.robot.RobotSettings`.)
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dockrl.errors import EvaluationError, PipelineError
from dockrl.executors import Executor
from dockrl.pipeline.refine.strategies import RANDOM, TAKEOVER, check_strategies
from dockrl.training.hyperparameters import TRIALS

if TYPE_CHECKING:
    from dockrl.evaluation.tasks.registry import Task

#: Who records the requested demonstrations: the simulated tele-operator or a human.
OPERATORS = ("sim", "human")
#: The arm the others are compared with (when it is one of the arms).
CONTROL_ARM = RANDOM


def _fail(name: str, problem: str) -> PipelineError:
    return PipelineError(f"refine: {name}: {problem}")


@dataclass(frozen=True)
class RefineConfig:
    """Loop parameters (the ``dockrl refine`` options).

    ``arms``: the strategies compared (each an arm; ``random`` is the
    control arm); ``takeover_back``: take over this many steps before the
    failure when the policy never entered an unlearnt state;
    ``stop_at_target``: stop once every arm reached ``target_success``
    (else run the whole budget, e.g. to compare final success).
    """

    iterations: int = 3
    demos_per_iteration: int = 5
    eval_episodes: int = 200
    target_success: float = 0.9
    max_demos: int | None = None
    seed: int = 0
    arms: tuple[str, ...] = (TAKEOVER, RANDOM)
    takeover_back: int = 3
    stop_at_target: bool = True
    cells: tuple[int, ...] = (4, 4, 3)
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        checks = {
            "iterations": self.iterations >= 0,
            "demos_per_iteration": self.demos_per_iteration >= 1,
            "eval_episodes": self.eval_episodes >= 1,
            "target_success": 0.0 <= self.target_success <= 1.0,
            "max_demos": self.max_demos is None or self.max_demos >= 0,
            "takeover_back": self.takeover_back >= 0,
        }
        for name, ok in checks.items():
            if not ok:
                msg = f"refine: {name}: out of range ({getattr(self, name)!r})"
                raise PipelineError(msg)
        object.__setattr__(self, "arms", check_strategies(self.arms))

    @property
    def control_arm(self) -> str | None:
        """The arm the others are compared with (``random``), if it runs."""
        return CONTROL_ARM if CONTROL_ARM in self.arms else None

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        d = asdict(self)
        d["cells"] = list(self.cells)
        d["arms"] = list(self.arms)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RefineConfig:
        """Inverse of :meth:`to_dict`."""
        return cls(**{**d, "cells": tuple(d["cells"]), "arms": tuple(d["arms"])})


@dataclass(frozen=True)
class RunSettings:
    """What a refine run trains with and where it commits (``state.json`` keeps them).

    >>> RunSettings(trials=0)
    Traceback (most recent call last):
    ...
    dockrl.errors.PipelineError: refine: trials: out of range (0)
    """

    activation: str = "gaussian"
    trials: int = TRIALS
    repo: str | None = None
    tag_prefix: str = ""

    def __post_init__(self) -> None:
        from dockrl.pipeline.stages.train import ACTIVATIONS

        if self.activation not in ACTIVATIONS:
            known = ", ".join(sorted(ACTIVATIONS))
            raise _fail("activation", f"{self.activation!r}: expected one of {known}")
        if self.trials < 1:
            raise _fail("trials", f"out of range ({self.trials!r})")


@dataclass(frozen=True)
class RefineOptions(RunSettings):
    """A refine run on the docking simulator (``dockrl refine --env``).

    ``env``: a docking task; ``operator``: ``sim`` (the simulated
    tele-operator records) or ``human`` (the loop writes requests and
    pauses); ``perception`` of the evaluation episodes; the episodes run on
    ``executor`` (a name, built for the run with ``workers`` / ``address``,
    or an open :class:`~dockrl.executors.Executor`).

    >>> RefineOptions(operator="robot")
    Traceback (most recent call last):
    ...
    dockrl.errors.PipelineError: operator: robot: expected one of ['sim', 'human']
    """

    env: str = "dock-forward"
    operator: str = "sim"
    perception: str = "analytic"
    workers: int = 1
    executor: str | Executor = "local"
    address: str | None = None

    def __post_init__(self) -> None:
        from dockrl.evaluation.tasks.registry import PERCEPTIONS

        super().__post_init__()
        if self.operator not in OPERATORS:
            msg = f"operator: {self.operator}: expected one of {list(OPERATORS)}"
            raise PipelineError(msg)
        if self.perception not in PERCEPTIONS:
            known = ", ".join(PERCEPTIONS)
            raise _fail("perception", f"{self.perception!r}: expected one of {known}")
        if self.workers < 1:
            raise _fail("workers", f"out of range ({self.workers!r})")
        self.scenario  # noqa: B018 - an unknown or non-docking env fails here

    @property
    def scenario(self) -> Any:
        """The docking scenario of ``env``."""
        from dockrl.evaluation.tasks.registry import get_task

        try:
            return get_task(self.env, docking=True, field="env").scenario
        except EvaluationError as err:
            raise PipelineError(str(err)) from err

    def run_params(self, repo: str) -> dict[str, Any]:
        """``params.run`` of ``state.json``: the settings a resumed run takes back."""
        return {
            "env": self.env,
            "activation": self.activation,
            "operator": self.operator,
            "perception": self.perception,
            "trials": self.trials,
            "repo": repo,
            "tag_prefix": self.tag_prefix,
        }

    def resumed(self, saved: dict[str, Any]) -> RefineOptions:
        """These options with a started run's saved settings (``params.run``) in place."""
        keys = ("env", "activation", "operator", "perception", "repo", "tag_prefix")
        given = {k: saved[k] for k in keys if k in saved}
        if "trials" in saved:
            given["trials"] = int(saved["trials"])
        return replace(self, **given)


@dataclass(frozen=True)
class TaskRefineOptions(RunSettings):
    """A refine run on a task file's task (``dockrl refine --task``).

    ``task``: a task file, a registered id or a :class:`~dockrl.evaluation.tasks.registry.Task`
    (None: the one recorded in the dataset); the task's operator records with
    ``operator_noise``; the episodes run on ``executor`` with ``workers``.
    """

    task: str | Path | Task | None = None
    workers: int = 1
    operator_noise: float = 0.1
    executor: str | Executor = "local"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.workers < 1:
            raise _fail("workers", f"out of range ({self.workers!r})")
        if not 0.0 <= self.operator_noise <= 1.0:
            raise _fail("operator_noise", f"out of range ({self.operator_noise!r})")

"""The CLI's choice lists, each read from the registry that defines the choices
(so a new task, executor, selection mode or activation appears in every command).

``--env`` is a :class:`RegistryChoice`: its choices are read from the task
registry whenever click uses them (parsing, ``--help``, completion), so a task
registered after the command module was imported is accepted.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from typing import Any

import click

from dockrl.evaluation.tasks.registry import PERCEPTIONS, task_ids
from dockrl.executors import EXECUTORS
from dockrl.pipeline.stages.train import ACTIVATIONS, ALGORITHMS
from dockrl.training.selection import SELECTIONS


class RegistryChoice(click.Choice[str]):
    """A :class:`click.Choice` whose choices are ``read()`` each time they are used."""

    def __init__(self, read: Callable[[], Sequence[str]]) -> None:
        self._read = read
        super().__init__(())

    @property
    def choices(self) -> tuple[str, ...]:
        """The registry's current choices."""
        return tuple(self._read())

    @choices.setter
    def choices(self, _value: Any) -> None:
        """Ignored: ``click.Choice.__init__`` assigns the (empty) initial choices."""


def lazy_choice(module: str, name: str) -> RegistryChoice:
    """A choice of the names in ``module.name`` (a tuple or a dict), imported when click
    first uses it (so ``dockrl --help`` does not import every stage)."""

    def read() -> list[str]:
        return list(getattr(importlib.import_module(module), name))

    return RegistryChoice(read)


def on_error_choice() -> RegistryChoice:
    """``--on-error`` of ingest and inspect: :data:`dockrl.pipeline.stages.ingest.ON_ERROR`."""
    return lazy_choice("dockrl.pipeline.stages.ingest", "ON_ERROR")


def video_codec_choice() -> RegistryChoice:
    """``--video-codec``: the encoders of
    :data:`dockrl.pipeline.stages.ingest_write.CODEC_PRESETS`."""
    return lazy_choice("dockrl.pipeline.stages.ingest_write", "CODEC_PRESETS")


def operator_choice() -> RegistryChoice:
    """``refine --operator``: :data:`dockrl.pipeline.refine.options.OPERATORS`."""
    return lazy_choice("dockrl.pipeline.refine.options", "OPERATORS")


def wall_choice() -> RegistryChoice:
    """``reproduce table1 --wall``: :data:`dockrl.evaluation.envs.gridworld.WALL_MODES`."""
    return lazy_choice("dockrl.evaluation.envs.gridworld", "WALL_MODES")


def order_choice() -> RegistryChoice:
    """``train --order``: the replay orders of :data:`dockrl.training.sarsa.ORDERS`."""
    return lazy_choice("dockrl.training.sarsa", "ORDERS")


def tasks() -> list[str]:
    """The ids of every registered task."""
    return task_ids()


def docking_tasks() -> list[str]:
    """The ids of the registered docking tasks."""
    return task_ids(docking=True)


def teleop_tasks() -> list[str]:
    """The ids of the tasks ``teleop-sim`` can drive: docking tasks and task files'."""
    from dockrl.evaluation.tasks.registry import tasks as all_tasks

    return [t.id for t in all_tasks() if t.docking or t.definition is not None]


def teleop_task_choice() -> RegistryChoice:
    """``--env`` of teleop-sim: docking tasks and registered task-file tasks."""
    return RegistryChoice(teleop_tasks)


def task_choice() -> RegistryChoice:
    """``--env`` of commands that take any task (evaluate)."""
    return RegistryChoice(tasks)


def docking_task_choice() -> RegistryChoice:
    """``--env`` of commands that need a docking task (teleop-sim, refine)."""
    return RegistryChoice(docking_tasks)


#: ``--perception``: the docking tasks' perception modes.
PERCEPTION_CHOICES = list(PERCEPTIONS)
#: ``--executor``.
EXECUTOR_CHOICES = list(EXECUTORS)
#: ``--action-selection`` / ``--mode``: how a policy picks actions at test time.
SELECTION_CHOICES = list(SELECTIONS)
#: ``--activation``.
ACTIVATION_CHOICES = sorted(ACTIVATIONS)
#: ``--algorithm``.
ALGORITHM_CHOICES = list(ALGORITHMS)

"""The CLI's choice lists, each read from the registry that defines the choices
(so a new task, executor, selection mode or activation appears in every command)."""

from __future__ import annotations

from dockrl.evaluation.tasks import PERCEPTIONS, task_ids
from dockrl.executors import EXECUTORS
from dockrl.pipeline.stages.train import ACTIVATIONS, ALGORITHMS
from dockrl.training.selection import SELECTIONS


def tasks() -> list[str]:
    """``--env`` of commands that take any task (evaluate)."""
    return task_ids()


def docking_tasks() -> list[str]:
    """``--env`` of commands that need a docking task (teleop-sim, refine)."""
    return task_ids(docking=True)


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

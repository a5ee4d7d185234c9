"""Tasks: what a task is (env, state, actions, outcome), the registry, gymnasium ids.

Front door: :func:`get_task` / :func:`task_ids` over the registry of
:class:`Task` (:func:`register_task` adds one).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from dockrl.evaluation.tasks.registry import (
        PERCEPTIONS,
        TASKS,
        Task,
        get_task,
        register_task,
        task_for_gym_id,
        task_ids,
        tasks,
    )

#: Each exported name and the module that defines it (imported on first use,
#: so importing one module of the package does not import them all).
_EXPORTS = {
    "PERCEPTIONS": "dockrl.evaluation.tasks.registry",
    "TASKS": "dockrl.evaluation.tasks.registry",
    "Task": "dockrl.evaluation.tasks.registry",
    "get_task": "dockrl.evaluation.tasks.registry",
    "register_task": "dockrl.evaluation.tasks.registry",
    "task_for_gym_id": "dockrl.evaluation.tasks.registry",
    "task_ids": "dockrl.evaluation.tasks.registry",
    "tasks": "dockrl.evaluation.tasks.registry",
}
__all__ = [
    "PERCEPTIONS",
    "TASKS",
    "Task",
    "get_task",
    "register_task",
    "task_for_gym_id",
    "task_ids",
    "tasks",
]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        msg = f"module {__name__!r} has no attribute {name!r}"
        raise AttributeError(msg)
    return getattr(importlib.import_module(module), name)

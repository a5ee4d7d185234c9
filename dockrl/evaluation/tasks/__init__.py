"""Tasks: what a task is (env, state, actions, outcome), the registry, task files.

Front door: :func:`get_task` / :func:`task_ids` over the registry of
:class:`Task` (:func:`register_task` adds one); :func:`resolve_task` takes an id
or a task file (:func:`load_task_file`, docs/tasks.md), whose env is a
:class:`TaskEnv` built in each worker by :class:`TaskEnvFactory`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from dockrl._exports import lazy_exports

if TYPE_CHECKING:
    from dockrl.evaluation.tasks.gym_task import (
        TaskEnv,
        TaskEnvFactory,
        check_task,
        task_record,
    )
    from dockrl.evaluation.tasks.registry import (
        ENTRY_POINT_GROUP,
        PERCEPTIONS,
        TASKS,
        Task,
        get_task,
        load_plugins,
        recorded_task,
        register_task,
        resolve_task,
        task_for_gym_id,
        task_from_definition,
        task_ids,
        task_mismatch,
        task_record_of,
        tasks,
    )
    from dockrl.evaluation.tasks.task_file import (
        TaskDefinition,
        load_task_file,
        parse_task_text,
    )

#: Each exported name and the module that defines it (imported on first use,
#: so importing one module of the package does not import them all).
_EXPORTS = {
    "ENTRY_POINT_GROUP": "dockrl.evaluation.tasks.registry",
    "PERCEPTIONS": "dockrl.evaluation.tasks.registry",
    "TASKS": "dockrl.evaluation.tasks.registry",
    "Task": "dockrl.evaluation.tasks.registry",
    "TaskDefinition": "dockrl.evaluation.tasks.task_file",
    "TaskEnv": "dockrl.evaluation.tasks.gym_task",
    "TaskEnvFactory": "dockrl.evaluation.tasks.gym_task",
    "check_task": "dockrl.evaluation.tasks.gym_task",
    "get_task": "dockrl.evaluation.tasks.registry",
    "load_plugins": "dockrl.evaluation.tasks.registry",
    "load_task_file": "dockrl.evaluation.tasks.task_file",
    "parse_task_text": "dockrl.evaluation.tasks.task_file",
    "register_task": "dockrl.evaluation.tasks.registry",
    "resolve_task": "dockrl.evaluation.tasks.registry",
    "task_for_gym_id": "dockrl.evaluation.tasks.registry",
    "task_from_definition": "dockrl.evaluation.tasks.registry",
    "task_ids": "dockrl.evaluation.tasks.registry",
    "task_record_of": "dockrl.evaluation.tasks.registry",
    "task_mismatch": "dockrl.evaluation.tasks.registry",
    "recorded_task": "dockrl.evaluation.tasks.registry",
    "task_record": "dockrl.evaluation.tasks.gym_task",
    "tasks": "dockrl.evaluation.tasks.registry",
}
__all__ = [
    "ENTRY_POINT_GROUP",
    "PERCEPTIONS",
    "TASKS",
    "Task",
    "TaskDefinition",
    "TaskEnv",
    "TaskEnvFactory",
    "check_task",
    "get_task",
    "load_plugins",
    "load_task_file",
    "parse_task_text",
    "recorded_task",
    "register_task",
    "resolve_task",
    "task_for_gym_id",
    "task_from_definition",
    "task_ids",
    "task_mismatch",
    "task_record",
    "task_record_of",
    "tasks",
]


__getattr__ = lazy_exports(__name__, _EXPORTS)

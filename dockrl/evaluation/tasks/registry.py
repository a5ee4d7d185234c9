"""The task registry: what a task is, in one place.

A :class:`Task` holds everything that differs between dockrl's tasks — its CLI
id, gymnasium id and entry point, the docking scenario (geometry), the state's
names and units, the ROS message type the simulated tele-operator records the
state as, the discretizer preset, the reset option naming a start pose, the
landmarks drawn in Fig. 8 and how a perceived pose is reconstructed. Every
table that used to spell these out (gymnasium registration, rollouts' env ids
and start options, teleop's tasks, evaluate's docking envs and landmarks,
refine's scenarios, the CLI's ``--env`` choices) reads :data:`TASKS`.

Adding a task is one :func:`register_task` call (tests use
:func:`registered_task`, which also removes it again). A task file
(docs/tasks.md) becomes a :class:`Task` through :func:`task_from_definition`
(``definition`` set: its env is built by
:class:`~dockrl.evaluation.tasks.gym_task.TaskEnvFactory`, not by a gymnasium
id); :func:`resolve_task` takes a registered id or a task file's path. Other
packages register tasks through the entry-point group :data:`ENTRY_POINT_GROUP`
(an entry point loads to a :class:`Task`, a task file's path, or a callable
returning either), read on first use of the registry.

>>> get_task("dock-forward").gym_id
'dockrl/DockForward-v0'
>>> [t.id for t in tasks(docking=True)]
['dock-backward', 'dock-forward']
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dockrl.errors import EvaluationError, TaskFileError
from dockrl.evaluation.envs.docking.perceived import backward_perceived_pose, forward_perceived_pose
from dockrl.evaluation.envs.docking.scenario import (
    BACKWARD,
    FORWARD,
    LEFT_ID,
    MARKERS,
    RIGHT_ID,
    Scenario,
)

if TYPE_CHECKING:
    from dockrl.evaluation.tasks.task_file import TaskDefinition

PerceivedPose = Callable[[Sequence[float | None]], list[float | None]]

#: The perception modes of the docking tasks (the keys of
#: ``dockrl.evaluation.envs.docking.envs.PERCEPTION_MODES``, which imports pybullet).
PERCEPTIONS = ("analytic", "rendered")


@dataclass(frozen=True)
class Task:
    """One task (see the module docstring).

    ``scenario`` is None for tasks without a docking station (the grid
    world); only docking tasks can be tele-operated (``teleop-sim``), take a
    ``perception`` mode and draw landmarks. ``entry_point`` is a gymnasium
    entry point (``"module:Class"`` or a callable).
    """

    id: str
    gym_id: str
    entry_point: str | Callable[..., Any]
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    preset: str
    start_option: str = "pose"
    scenario: Scenario | None = None
    #: ROS 2 message type of the recorded state (teleop-sim's ``/docking/state``)
    state_type: str | None = None
    #: the task string of the recordings' frames
    task_text: str = ""
    #: states may hold NaN (a marker not detected); ingest's ``allow_nan``
    allow_nan: bool = False
    perceived_pose: PerceivedPose | None = None
    #: the parsed task file of a task-file task (None for dockrl's own envs)
    definition: TaskDefinition | None = None

    def __post_init__(self) -> None:
        if len(self.state_units) != len(self.state_names):
            msg = f"task {self.id}: state_units: one per state name {list(self.state_names)}"
            raise EvaluationError(msg)
        if self.scenario is not None and not self.state_type:
            msg = f"task {self.id}: state_type: a docking task records its state as a ROS type"
            raise EvaluationError(msg)

    @property
    def docking(self) -> bool:
        """A docking task (scenario, camera perception, tele-operation)."""
        return self.scenario is not None

    @property
    def landmarks(self) -> list[tuple[float, float]]:
        """Fig. 8's landmarks (m): the two small markers of the station."""
        if self.scenario is None:
            return []
        ids = (LEFT_ID, RIGHT_ID)
        return [(0.0, m.y) for m in MARKERS if m.marker_id in ids]


#: CLI id -> task, in registration order.
TASKS: dict[str, Task] = {}

#: The Python entry-point group other packages register tasks in.
ENTRY_POINT_GROUP = "dockrl.tasks"
_plugins_loaded = False


def register_task(task: Task) -> Task:
    """Add ``task`` (and its gymnasium id, unless a task file's); a taken id is an error."""
    import gymnasium as gym

    if task.id in TASKS:
        msg = f"task: {task.id!r} is already registered"
        raise EvaluationError(msg)
    TASKS[task.id] = task
    if task.definition is None and task.gym_id not in gym.registry:
        gym.register(id=task.gym_id, entry_point=task.entry_point)
    return task


def task_from_definition(definition: TaskDefinition) -> Task:
    """The :class:`Task` of a parsed task file (its env comes from the definition)."""
    from dockrl.evaluation.tasks.gym_task import GYM_PREFIX, TaskEnvFactory

    return Task(
        definition.name,
        GYM_PREFIX + definition.name,
        TaskEnvFactory(definition),
        definition.state_names,
        definition.state_units,
        preset="",
        task_text=definition.description or definition.name,
        definition=definition,
    )


def _plugin_task(value: Any, where: str) -> Task:
    from dockrl.evaluation.tasks.task_file import TaskDefinition, load_task_file

    if callable(value) and not isinstance(value, Task):
        value = value()
    if isinstance(value, str | Path):
        value = load_task_file(value)
    if isinstance(value, TaskDefinition):
        value = task_from_definition(value)
    if not isinstance(value, Task):
        msg = (
            f"{where}: expected a Task, a task file path or a callable, got {type(value).__name__}"
        )
        raise TaskFileError(msg)
    return value


def load_plugins() -> list[str]:
    """Register the tasks of the ``dockrl.tasks`` entry points (once); returns their ids."""
    global _plugins_loaded
    if _plugins_loaded:
        return []
    _plugins_loaded = True
    from importlib.metadata import entry_points

    added = []
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        where = f"entry point {ENTRY_POINT_GROUP}:{ep.name} ({ep.value})"
        try:
            value = ep.load()
        except Exception as err:
            msg = f"{where}: cannot import it ({err})"
            raise TaskFileError(msg) from err
        task = _plugin_task(value, where)
        if task.id not in TASKS:
            register_task(task)
            added.append(task.id)
    return added


def resolve_task(name: str | Path, *, field: str = "task") -> Task:
    """A registered task id (or gymnasium id), or a task file's path (``*.toml``)."""
    from dockrl.evaluation.tasks.task_file import load_task_file

    text = str(name)
    if text.endswith(".toml") or Path(text).is_file():
        return task_from_definition(load_task_file(text))
    return get_task(text, field=field)


@contextlib.contextmanager
def registered_task(task: Task) -> Iterator[Task]:
    """``task`` registered for the ``with`` block only (for tests)."""
    import gymnasium as gym

    had_gym = task.gym_id in gym.registry
    register_task(task)
    try:
        yield task
    finally:
        TASKS.pop(task.id, None)
        if not had_gym:
            gym.registry.pop(task.gym_id, None)


def get_task(name: str, *, docking: bool = False, field: str = "env") -> Task:
    """The task of a CLI id or gymnasium id; ``docking=True`` refuses the others.

    Errors name ``field`` (the parameter) and the choices.
    """
    load_plugins()
    task = TASKS.get(name) or next((t for t in TASKS.values() if t.gym_id == name), None)
    if task is None or (docking and not task.docking):
        kind = "docking task" if docking else "task"
        known = ", ".join(task_ids(docking=docking))
        msg = f"{field}: unknown {kind} {name!r} (known: {known})"
        raise EvaluationError(msg)
    return task


def task_for_gym_id(gym_id: str) -> Task | None:
    """The registered task of a gymnasium id, if any."""
    load_plugins()
    return next((t for t in TASKS.values() if t.gym_id == gym_id), None)


def tasks(*, docking: bool = False) -> list[Task]:
    """Registered tasks sorted by id (docking tasks only with ``docking``)."""
    load_plugins()
    return sorted((t for t in TASKS.values() if t.docking or not docking), key=lambda t: t.id)


def task_ids(*, docking: bool = False) -> list[str]:
    """The CLI ids of :func:`tasks` (the ``--env`` choices)."""
    return [t.id for t in tasks(docking=docking)]


for _task in (
    Task(
        "gridworld",
        "dockrl/GridWorld-v0",
        "dockrl.evaluation.envs.gridworld:GridWorldEnv",
        ("x", "y"),
        ("cell", "cell"),
        "gridworld-25",
        start_option="start_pose",
    ),
    Task(
        "dock-forward",
        "dockrl/DockForward-v0",
        "dockrl.evaluation.envs.docking.envs:DockForwardEnv",
        ("d", "phi", "alpha"),
        ("cm", "cm", "rad"),
        "dock-forward",
        scenario=FORWARD,
        state_type="dockrl_msgs/msg/DockForwardState",
        task_text="dock forward",
        allow_nan=True,
        perceived_pose=forward_perceived_pose,
    ),
    Task(
        "dock-backward",
        "dockrl/DockBackward-v0",
        "dockrl.evaluation.envs.docking.envs:DockBackwardEnv",
        ("size_left", "size_right", "head_pan"),
        ("cm", "cm", "rad"),
        "dock-backward",
        scenario=BACKWARD,
        state_type="dockrl_msgs/msg/DockBackwardState",
        task_text="dock backward",
        allow_nan=True,
        perceived_pose=backward_perceived_pose,
    ),
):
    register_task(_task)


def task_record_of(task: Task) -> dict[str, Any]:
    """What a dataset's sidecar and a policy keep of ``task`` (its ``task`` key): a task
    file's content, env, kwargs and versions, or a built-in task's id and gymnasium id."""
    if task.definition is not None:
        from dockrl.evaluation.tasks.gym_task import task_record

        return task_record(task.definition)
    import gymnasium

    return {"name": task.id, "env_id": task.gym_id, "gymnasium_version": gymnasium.__version__}


def recorded_task(record: Any, where: str) -> Task:
    """The task of a :func:`task_record_of` record (``where`` names its holder)."""
    from dockrl.evaluation.tasks.task_file import parse_task_text

    if not isinstance(record, dict) or not isinstance(record.get("name"), str):
        msg = f"{where}: task: expected an object with a name, got {record!r}"
        raise TaskFileError(msg)
    content = record.get("content")
    if isinstance(content, str):
        source = f"{where}: task {record['name']} ({record.get('file') or 'task.toml'})"
        base = record.get("base_dir")
        base_dir = base if isinstance(base, str) else "."
        return task_from_definition(parse_task_text(content, source, base_dir))
    return get_task(record["name"], field=f"{where}: task")


def task_mismatch(given: Task, record: Any, where: str) -> str | None:
    """A warning naming both tasks when ``given`` is not the task ``record`` describes."""
    if not isinstance(record, dict):
        return None
    mine = task_record_of(given)
    keys = ("name", "content", "env_id", "entry_point", "kwargs", "max_episode_steps")
    # (not base_dir: the same file content elsewhere is the same task)
    differ = [k for k in keys if k in record and mine.get(k) != record.get(k)]
    if not differ:
        return None
    return (
        f"task {given.id!r} ({mine.get('env_id') or mine.get('entry_point')}) differs from the"
        f" task {record.get('name')!r} ({record.get('env_id') or record.get('entry_point')})"
        f" recorded in {where} ({', '.join(differ)} differ)"
    )

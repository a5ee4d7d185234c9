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
:func:`registered_task`, which also removes it again).

>>> get_task("dock-forward").gym_id
'dockrl/DockForward-v0'
>>> [t.id for t in tasks(docking=True)]
['dock-backward', 'dock-forward']
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.perceived import backward_perceived_pose, forward_perceived_pose
from dockrl.evaluation.envs.docking.scenario import (
    BACKWARD,
    FORWARD,
    LEFT_ID,
    MARKERS,
    RIGHT_ID,
    Scenario,
)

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


def register_task(task: Task) -> Task:
    """Add ``task`` (and its gymnasium id); an id already taken is an error."""
    import gymnasium as gym

    if task.id in TASKS:
        msg = f"task: {task.id!r} is already registered"
        raise EvaluationError(msg)
    TASKS[task.id] = task
    if task.gym_id not in gym.registry:
        gym.register(id=task.gym_id, entry_point=task.entry_point)
    return task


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
    task = TASKS.get(name) or next((t for t in TASKS.values() if t.gym_id == name), None)
    if task is None or (docking and not task.docking):
        kind = "docking task" if docking else "task"
        known = ", ".join(task_ids(docking=docking))
        msg = f"{field}: unknown {kind} {name!r} (known: {known})"
        raise EvaluationError(msg)
    return task


def task_for_gym_id(gym_id: str) -> Task | None:
    """The registered task of a gymnasium id, if any."""
    return next((t for t in TASKS.values() if t.gym_id == gym_id), None)


def tasks(*, docking: bool = False) -> list[Task]:
    """Registered tasks sorted by id (docking tasks only with ``docking``)."""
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

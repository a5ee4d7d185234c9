"""The task file: a TOML description of a task in any Gymnasium environment.

A task file says, without any dockrl code, which environment to make, how an
observation becomes the dataset's state, how an action label becomes an env
action, how an episode's outcome is read and who the operator is
(docs/tasks.md is the reference)::

    name = "mountaincar"
    [env]
    id = "MountainCar-v0"        # or "package.module:Env-v0", or entry_point = "pkg.mod:Class"
    kwargs = {}
    max_episode_steps = 200
    [state]                      # one entry per state component, in the spec's order
    position = "observation[0]"
    velocity = "observation[1]"
    [actions]                    # label -> Discrete index (or a vector for Box actions)
    LEFT = 0
    NONE = 1
    RIGHT = 2
    [outcome]
    success = "terminated"       # "terminated" | "truncated" | "info.<key>" | "reward"
    [outcome.aborts]             # event -> abort reason in the outcome table
    truncated = "time_limit"
    [operator]
    function = "operator.py:act" # or "package.module:function", or "human"

:func:`load_task_file` parses and checks a file into a :class:`TaskDefinition`
(pure data, picklable: a worker builds its env from it); every error is one
line naming the file and the key. :func:`parse_task_text` does the same for a
file's content (the copy a dataset's sidecar keeps).

>>> d = parse_task_text(EXAMPLE, "task.toml")
>>> d.name, d.state_names, d.action_names, d.success
('demo', ('position', 'velocity'), ('LEFT', 'RIGHT'), 'terminated')
>>> d.state[1].paths
(('observation', 1),)
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dockrl.errors import TaskFileError

#: A small task file (the doctest above and docs/tasks.md use it).
EXAMPLE = """
name = "demo"
[env]
id = "MountainCar-v0"
[state]
position = "observation[0]"
velocity = "observation[1]"
[actions]
LEFT = 0
RIGHT = 2
[outcome]
success = "terminated"
"""

#: How success is read (``outcome.success``).
SUCCESS_MODES = ("terminated", "truncated", "reward", "info.<key>")
#: The events an ``[outcome.aborts]`` key may name besides ``info.<key>``.
ABORT_EVENTS = ("terminated", "truncated")
#: ``operator.function`` of a person at the keyboard (no simulated operator).
HUMAN = "human"

_TOP_KEYS = {"name", "description", "env", "state", "actions", "outcome", "operator"}
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_STEP = re.compile(r"\[(-?\d+)\]|\.([A-Za-z_][A-Za-z0-9_\-]*)")

Path_ = tuple[str | int, ...]


@dataclass(frozen=True)
class StateComponent:
    """One state component: a path into the observation, or the difference of two."""

    name: str
    expression: str
    paths: tuple[Path_, ...]  # one path, or (a, b) for ``a - b``


@dataclass(frozen=True)
class TaskDefinition:
    """A parsed task file (see the module docstring); pure data, picklable.

    ``state`` is empty when ``state_hook`` (``"package.module:function"``,
    observation -> list of floats) computes the state; ``state_names`` then
    come from ``[state] names``. ``actions`` maps each label to a Discrete
    index (int) or a Box action vector (tuple of floats).
    """

    name: str
    source: str  # the file's path (as given) or "<sidecar>"
    text: str  # the file's content
    base_dir: str  # the directory relative ``file.py:function`` hooks resolve from
    env_id: str | None
    entry_point: str | None
    kwargs: Mapping[str, Any]
    max_episode_steps: int | None
    state_names: tuple[str, ...]
    state: tuple[StateComponent, ...]
    state_hook: str | None
    actions: Mapping[str, int | tuple[float, ...]]
    success: str
    reward_threshold: float | None
    aborts: Mapping[str, str]
    operator: str | None
    description: str = ""
    state_units: tuple[str, ...] = field(default=())

    @property
    def action_names(self) -> tuple[str, ...]:
        """The action labels, in file order (the policy's action order)."""
        return tuple(self.actions)

    @property
    def env_label(self) -> str:
        """The env id or the entry point (what an error or a warning names)."""
        return self.env_id or str(self.entry_point)

    def record(self) -> dict[str, Any]:
        """What a dataset's sidecar keeps of the task (``task`` key), versions added by
        :func:`dockrl.evaluation.tasks.gym_task.task_record`."""
        return {
            "name": self.name,
            "file": Path(self.source).name,
            "content": self.text,
            "env_id": self.env_id,
            "entry_point": self.entry_point,
            "kwargs": dict(self.kwargs),
            "max_episode_steps": self.max_episode_steps,
            # where relative ``file.py:name`` hooks were found (they resolve from it)
            "base_dir": self.base_dir,
        }


def _err(where: str, key: str, what: str) -> TaskFileError:
    return TaskFileError(f"{where}: {key}: {what}")


def _table(raw: Mapping[str, Any], key: str, where: str, *, required: bool) -> dict[str, Any]:
    value = raw.get(key)
    if value is None:
        if required:
            raise _err(where, key, "missing table")
        return {}
    if not isinstance(value, Mapping):
        raise _err(where, key, f"must be a table, got {value!r}")
    return dict(value)


def _str(raw: Mapping[str, Any], key: str, where: str, *, default: str | None = None) -> Any:
    value = raw.get(key, default)
    if value is not None and (not isinstance(value, str) or not value.strip()):
        raise _err(where, key, f"must be a non-empty string, got {value!r}")
    return value


def parse_path(text: str, where: str, key: str) -> Path_:
    """``observation[0]``, ``desired_goal[1]``, ``observation.pos[2]`` -> path steps.

    A path starts at ``observation`` (the whole observation) or at a key of a
    Dict observation; ``[i]`` indexes, ``.key`` looks up.

    >>> parse_path("observation[0]", "t", "k"), parse_path("achieved_goal[-1]", "t", "k")
    (('observation', 0), ('observation', 'achieved_goal', -1))
    """
    s = text.strip()
    head = re.match(r"^[A-Za-z_][A-Za-z0-9_\-]*", s)
    if head is None:
        raise _err(where, key, f"{text!r} is not a path (e.g. observation[0] or goal[1])")
    root = head.group(0)
    steps: list[str | int] = ["observation"] if root == "observation" else ["observation", root]
    pos = head.end()
    while pos < len(s):
        m = _STEP.match(s, pos)
        if m is None:
            raise _err(where, key, f"{text!r}: cannot read {s[pos:]!r} (use [index] or .key)")
        steps.append(int(m.group(1)) if m.group(1) is not None else m.group(2))
        pos = m.end()
    return tuple(steps)


def _state(
    raw: dict[str, Any], where: str
) -> tuple[tuple[str, ...], tuple[StateComponent, ...], str | None, tuple[str, ...]]:
    hook = _str(raw, "hook", where + ": state")
    units = raw.pop("units", None)
    names_raw = raw.pop("names", None)
    raw.pop("hook", None)
    comps: list[StateComponent] = []
    if hook is not None:
        if raw:
            raise _err(where, f"state.{next(iter(raw))}", "a state hook takes no paths")
        if (
            not isinstance(names_raw, list)
            or not names_raw
            or not all(isinstance(n, str) for n in names_raw)
        ):
            raise _err(where, "state.names", "a state hook needs names = [...] (one per value)")
        names = tuple(names_raw)
    else:
        if names_raw is not None:
            raise _err(where, "state.names", "only with a state hook (paths are named by key)")
        if not raw:
            raise _err(where, "state", "needs one entry per state component (or a hook)")
        for name, expr in raw.items():
            key = f"state.{name}"
            if not isinstance(expr, str):
                raise _err(where, key, f"must be a path string, got {expr!r}")
            parts = expr.split(" - ")
            if len(parts) > 2:
                raise _err(where, key, f"{expr!r}: at most one difference 'a - b'")
            paths = tuple(parse_path(p, where, key) for p in parts)
            comps.append(StateComponent(name, expr, paths))
        names = tuple(c.name for c in comps)
    for n in names:
        if not _NAME.match(n):
            raise _err(where, f"state.{n}", "a state name is a letter or _ then letters, digits, _")
    unit_list: tuple[str, ...] = ()
    if units is not None:
        if not isinstance(units, list) or len(units) != len(names):
            raise _err(where, "state.units", f"one unit string per state name {list(names)}")
        unit_list = tuple(str(u) for u in units)
    return names, tuple(comps), hook, unit_list


def _actions(raw: dict[str, Any], where: str) -> dict[str, int | tuple[float, ...]]:
    if not raw:
        raise _err(where, "actions", "needs one entry per action label")
    out: dict[str, int | tuple[float, ...]] = {}
    for label, value in raw.items():
        key = f"actions.{label}"
        if isinstance(value, bool):
            raise _err(where, key, f"must be a Discrete index or a vector, got {value!r}")
        if isinstance(value, int):
            if value < 0:
                raise _err(where, key, f"a Discrete index is >= 0, got {value}")
            out[label] = value
        elif (
            isinstance(value, list)
            and value
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        ):
            out[label] = tuple(float(v) for v in value)
        else:
            raise _err(where, key, f"must be a Discrete index or a list of numbers, got {value!r}")
    kinds = {isinstance(v, int) for v in out.values()}
    if len(kinds) > 1:
        raise _err(where, "actions", "all indices (Discrete) or all vectors (Box), not both")
    dims = {len(v) for v in out.values() if isinstance(v, tuple)}
    if len(dims) > 1:
        raise _err(where, "actions", f"vectors of one length, got lengths {sorted(dims)}")
    return out


def _outcome(raw: dict[str, Any], where: str) -> tuple[str, float | None, dict[str, str]]:
    known = {"success", "reward_threshold", "aborts"}
    for key in raw:
        if key not in known:
            raise _err(where, f"outcome.{key}", f"unknown key (known: {', '.join(sorted(known))})")
    success = _str(raw, "success", where + ": outcome", default="terminated")
    ok = success in ("terminated", "truncated", "reward") or (
        success.startswith("info.") and len(success) > 5
    )
    if not ok:
        raise _err(where, "outcome.success", f"{success!r}: one of {', '.join(SUCCESS_MODES)}")
    threshold = raw.get("reward_threshold")
    if success == "reward":
        if isinstance(threshold, bool) or not isinstance(threshold, int | float):
            raise _err(where, "outcome.reward_threshold", "a number (success = 'reward')")
        threshold = float(threshold)
    elif threshold is not None:
        raise _err(where, "outcome.reward_threshold", "only with success = 'reward'")
    aborts_raw = _table(raw, "aborts", where + ": outcome", required=False)
    aborts: dict[str, str] = {}
    for event, reason in aborts_raw.items():
        key = f"outcome.aborts.{event}"
        if event not in ABORT_EVENTS and not (event.startswith("info.") and len(event) > 5):
            raise _err(where, key, f"an event is {', '.join(ABORT_EVENTS)} or info.<key>")
        if event == success:
            raise _err(where, key, "is the success event")
        if not isinstance(reason, str) or not reason:
            raise _err(where, key, f"the abort reason must be a string, got {reason!r}")
        aborts[event] = reason
    return success, threshold, aborts


def _env(
    raw: dict[str, Any], where: str
) -> tuple[str | None, str | None, dict[str, Any], int | None]:
    known = {"id", "entry_point", "kwargs", "max_episode_steps"}
    for key in raw:
        if key not in known:
            raise _err(where, f"env.{key}", f"unknown key (known: {', '.join(sorted(known))})")
    env_id = _str(raw, "id", where + ": env")
    entry = _str(raw, "entry_point", where + ": env")
    if (env_id is None) == (entry is None):
        raise _err(where, "env", "exactly one of id or entry_point")
    if entry is not None and ":" not in entry:
        raise _err(where, "env.entry_point", f"{entry!r}: expected 'package.module:Class'")
    kwargs = _table(raw, "kwargs", where + ": env", required=False)
    steps = raw.get("max_episode_steps")
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int) or steps < 1):
        raise _err(where, "env.max_episode_steps", f"a positive integer, got {steps!r}")
    return env_id, entry, kwargs, steps


def parse_task_text(text: str, source: str, base_dir: str | Path = ".") -> TaskDefinition:
    """Parse and check a task file's content (``source`` names it in errors)."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        msg = f"{source}: not valid TOML: {err}"
        raise TaskFileError(msg) from err
    for key in raw:
        if key not in _TOP_KEYS:
            raise _err(source, key, f"unknown key (known: {', '.join(sorted(_TOP_KEYS))})")
    name = _str(raw, "name", source)
    if name is None:
        raise _err(source, "name", "missing (the task's id)")
    env_id, entry, kwargs, steps = _env(_table(raw, "env", source, required=True), source)
    names, comps, hook, units = _state(_table(raw, "state", source, required=True), source)
    actions = _actions(_table(raw, "actions", source, required=True), source)
    success, threshold, aborts = _outcome(_table(raw, "outcome", source, required=False), source)
    op_table = _table(raw, "operator", source, required=False)
    for key in op_table:
        if key != "function":
            raise _err(source, f"operator.{key}", "unknown key (known: function)")
    operator = _str(op_table, "function", source + ": operator")
    if operator is not None and operator != HUMAN and ":" not in operator:
        raise _err(source, "operator.function", f"{operator!r}: 'module:function' or 'human'")
    return TaskDefinition(
        name=name,
        source=source,
        text=text,
        base_dir=str(base_dir),
        env_id=env_id,
        entry_point=entry,
        kwargs=kwargs,
        max_episode_steps=steps,
        state_names=names,
        state=comps,
        state_hook=hook,
        actions=actions,
        success=success,
        reward_threshold=threshold,
        aborts=aborts,
        operator=operator,
        description=str(raw.get("description", "")),
        state_units=units or tuple("" for _ in names),
    )


def load_task_file(path: str | Path) -> TaskDefinition:
    """Read and check a task file; relative hooks resolve from its directory."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError as err:
        msg = f"{p}: no such task file"
        raise TaskFileError(msg) from err
    except (OSError, UnicodeDecodeError) as err:
        reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        msg = f"{p}: cannot read the task file: {reason}"
        raise TaskFileError(msg) from err
    return parse_task_text(text, str(p), p.resolve().parent)

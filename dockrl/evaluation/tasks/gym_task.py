"""A task file's environment: any Gymnasium env behind dockrl's task conventions.

:class:`TaskEnv` wraps the env a :class:`~dockrl.evaluation.tasks.task_file.TaskDefinition`
names and speaks what dockrl's rollouts and recorders expect of a task env:

- ``action_names`` and ``step(index)``: the policy's action index becomes the
  file's Discrete index or Box vector (checked against the action space);
- ``to_state(obs)``: the state components of the file, in its order (paths
  into Box / Dict / Discrete observations, differences, or a hook);
- ``info["outcome"]`` / ``info["abort_reason"]`` at the end of an episode (the
  ``[outcome]`` table), ``info["true_pose"]`` = the state (the state-space path
  evaluate plots);
- an exception inside the env's ``reset`` / ``step`` is one
  :class:`~dockrl.errors.TaskFileError` naming the file, the env and the step.

:func:`replay_prefix` reaches a step of a recorded episode again (reset with its seed,
replay its actions, check the states match): a take-over point in an env that cannot
be put into a state.

:class:`TaskEnvFactory` is the picklable zero-argument factory an executor's
worker calls: it holds the definition (data), never an env.

>>> from dockrl.evaluation.tasks.task_file import EXAMPLE, parse_task_text
>>> env = TaskEnvFactory(parse_task_text(EXAMPLE, "task.toml"))()
>>> obs, info = env.reset(seed=0)
>>> env.action_names, len(info["true_pose"])
(('LEFT', 'RIGHT'), 2)
>>> env.close()
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dockrl.errors import DockrlError, TaskFileError
from dockrl.evaluation.tasks.task_file import StateComponent, TaskDefinition

#: Gymnasium id prefix of task-file tasks registered in dockrl's task registry.
GYM_PREFIX = "dockrl-task/"


def load_object(spec: str, base_dir: str, where: str, key: str) -> Any:
    """``"package.module:name"`` or ``"file.py:name"`` (relative to ``base_dir``).

    Errors name the task file and key, e.g. ``task.toml: operator.function:
    cannot import 'nope' (No module named 'nope')``.
    """
    module_part, _, attr = spec.rpartition(":")
    if not module_part or not attr:
        msg = f"{where}: {key}: {spec!r}: expected 'package.module:name' or 'file.py:name'"
        raise TaskFileError(msg)
    try:
        if module_part.endswith(".py"):
            module = _load_file_module(Path(base_dir) / module_part)
        else:
            module = importlib.import_module(module_part)
    except (ImportError, OSError, SyntaxError) as err:
        msg = f"{where}: {key}: cannot import {module_part!r} ({err})"
        raise TaskFileError(msg) from err
    obj = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            msg = f"{where}: {key}: {module_part!r} has no {attr!r}"
            raise TaskFileError(msg)
        obj = getattr(obj, part)
    return obj


def _load_file_module(path: Path) -> Any:
    resolved = path.resolve()
    name = "dockrl_task_" + hashlib.sha1(str(resolved).encode()).hexdigest()[:12]
    if name in sys.modules:
        return sys.modules[name]
    if not resolved.is_file():
        msg = f"no such file {path}"
        raise ImportError(msg)
    spec = importlib.util.spec_from_file_location(name, resolved)
    if spec is None or spec.loader is None:  # pragma: no cover - a .py path always has one
        msg = f"cannot load {path}"
        raise ImportError(msg)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    return module


def _fast_lookup(obs: Any, path: tuple[str | int, ...]) -> float | None:
    """``_lookup`` for dict keys and indices into 1-D arrays (None: take the full path)."""
    value = obs
    for step in path[1:]:
        if isinstance(step, str):
            if type(value) is not dict or step not in value:
                return None
        elif (
            type(value) is not np.ndarray or value.ndim != 1 or not -value.size <= step < value.size
        ):
            return None
        value = value[step]
    if type(value) is np.ndarray or isinstance(value, Mapping | str | bytes):
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def _lookup(obs: Any, path: tuple[str | int, ...], where: str, key: str) -> float:
    fast = _fast_lookup(obs, path)
    if fast is not None:
        return fast
    value = obs
    shown = "observation"
    for step in path[1:]:
        try:
            if isinstance(step, str):
                if not isinstance(value, Mapping):
                    raise KeyError(step)
                value = value[step]
                shown += f".{step}" if shown != "observation" else f"[{step!r}]"
            else:
                value = np.asarray(value).reshape(-1)[step] if np.ndim(value) else value[step]
                shown += f"[{step}]"
        except (KeyError, IndexError, TypeError):
            have = sorted(value) if isinstance(value, Mapping) else f"shape {np.shape(value)}"
            msg = f"{where}: {key}: {shown} has no {step!r} (the observation has {have})"
            raise TaskFileError(msg) from None
    if isinstance(value, Mapping) or np.size(value) != 1:
        msg = f"{where}: {key}: {shown} is not one number (shape {np.shape(value)})"
        raise TaskFileError(msg)
    return float(np.asarray(value, dtype=np.float64).reshape(-1)[0])


def component_value(comp: StateComponent, obs: Any, where: str) -> float:
    """The value of one state component in observation ``obs``."""
    key = f"state.{comp.name}"
    values = [_lookup(obs, p, where, key) for p in comp.paths]
    return values[0] - values[1] if len(values) == 2 else values[0]


def make_base_env(d: TaskDefinition) -> Any:
    """The env the file names (``gymnasium.make`` or the entry point), with its time limit."""
    import gymnasium

    kwargs = dict(d.kwargs)
    if d.entry_point is not None:
        creator = load_object(d.entry_point, d.base_dir, d.source, "env.entry_point")
        try:
            env = creator(**kwargs)
        except DockrlError:
            raise
        except Exception as err:
            msg = f"{d.source}: env.entry_point: {d.entry_point}(**kwargs) raised {err!r}"
            raise TaskFileError(msg) from err
        if d.max_episode_steps is not None:
            env = gymnasium.wrappers.TimeLimit(env, d.max_episode_steps)
        return env
    if d.max_episode_steps is not None:
        kwargs["max_episode_steps"] = d.max_episode_steps
    try:
        return gymnasium.make(str(d.env_id), **kwargs)
    except (gymnasium.error.Error, ModuleNotFoundError, ImportError) as err:
        msg = f"{d.source}: env.id: cannot make {d.env_id!r} ({err})"
        raise TaskFileError(msg) from err
    except TypeError as err:
        msg = f"{d.source}: env.kwargs: {d.env_id} does not take them ({err})"
        raise TaskFileError(msg) from err


def _env_actions(d: TaskDefinition, space: Any) -> list[Any]:
    """The env action of each label, checked against ``space`` (Discrete or Box)."""
    import gymnasium

    out: list[Any] = []
    for label, value in d.actions.items():
        key = f"actions.{label}"
        if isinstance(space, gymnasium.spaces.Discrete):
            if not isinstance(value, int):
                msg = f"{d.source}: {key}: the action space is {space}; give an index"
                raise TaskFileError(msg)
            if not space.start <= value < space.start + space.n:
                msg = f"{d.source}: {key}: index {value} is outside the action space {space}"
                raise TaskFileError(msg)
            out.append(int(value))  # a Python int: Discrete.contains checks it fastest
        elif isinstance(space, gymnasium.spaces.Box):
            vec = np.asarray(value, dtype=space.dtype)
            if isinstance(value, int) or vec.shape != space.shape:
                shape = np.shape(value)
                msg = f"{d.source}: {key}: shape {shape} does not fit the action space {space}"
                raise TaskFileError(msg)
            if not space.contains(vec):
                msg = f"{d.source}: {key}: {list(value)} is outside the action space {space}"
                raise TaskFileError(msg)
            out.append(vec)
        else:
            msg = f"{d.source}: actions: action space {space} (only Discrete and Box)"
            raise TaskFileError(msg)
    return out


class TaskEnv:
    """A task file's env with dockrl's conventions (see the module docstring)."""

    def __init__(self, definition: TaskDefinition) -> None:
        self.definition = definition
        self.env = make_base_env(definition)
        self.action_names = definition.action_names
        self._actions = _env_actions(definition, self.env.action_space)
        hook = definition.state_hook
        self._hook: Callable[[Any], Any] | None = (
            load_object(hook, definition.base_dir, definition.source, "state.hook")
            if hook
            else None
        )
        self.spec = getattr(self.env, "spec", None)
        self._steps = 0
        self._seed: int | None = None
        #: the last observation from reset / step and its state (to_state of it again is free)
        self._last: tuple[Any, np.ndarray[Any, np.dtype[np.float64]]] | None = None
        #: ``observation[i]`` components only: their indices (one numpy take per state)
        simple = all(len(c.paths) == 1 and len(c.paths[0]) == 2 for c in definition.state)
        ints = [c.paths[0][1] for c in definition.state] if simple else []
        self._take = (
            np.array(ints, dtype=np.int64)
            if ints and all(isinstance(i, int) for i in ints) and self._hook is None
            else None
        )

    @property
    def unwrapped(self) -> TaskEnv:
        return self

    @property
    def action_space(self) -> Any:
        return self.env.action_space

    @property
    def observation_space(self) -> Any:
        return self.env.observation_space

    def to_state(self, obs: Any) -> np.ndarray[Any, np.dtype[np.float64]]:
        """The state components of ``obs`` in the file's order."""
        last = self._last
        if last is not None and last[0] is obs:  # computed by the reset / step that returned it
            return last[1].copy()
        return self._compute_state(obs)

    def _observed(self, obs: Any) -> list[float]:
        """The state of a new observation (kept for to_state), as the info's true pose."""
        state = self._compute_state(obs)
        self._last = (obs, state)
        return state.tolist()  # type: ignore[no-any-return]

    def _compute_state(self, obs: Any) -> np.ndarray[Any, np.dtype[np.float64]]:
        d = self.definition
        take = self._take
        if take is not None and type(obs) is np.ndarray and obs.ndim == 1:
            try:
                return np.asarray(obs, dtype=np.float64)[take]
            except IndexError:
                pass  # the component-wise path names the bad one
        if self._hook is not None:
            try:
                values = np.asarray(self._hook(obs), dtype=np.float64).reshape(-1)
            except Exception as err:
                msg = f"{d.source}: state.hook: {d.state_hook} raised {err!r}"
                raise TaskFileError(msg) from err
            if values.size != len(d.state_names):
                msg = (
                    f"{d.source}: state.hook: returned {values.size} values for "
                    f"{len(d.state_names)} names {list(d.state_names)}"
                )
                raise TaskFileError(msg)
            return values
        return np.array([component_value(c, obs, d.source) for c in d.state], dtype=np.float64)

    def _call(self, what: str, fn: Callable[[], Any]) -> Any:
        try:
            return fn()
        except DockrlError:
            raise
        except Exception as err:
            raise self._failed(what, err) from err

    def _failed(self, what: str, err: Exception) -> TaskFileError:
        d = self.definition
        msg = (
            f"{d.source}: env {d.env_label}: {what} raised {type(err).__name__}: {err}"
            f" (reset seed {self._seed})"
        )
        return TaskFileError(msg)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        self._steps, self._seed = 0, seed
        obs, info = self._call("reset", lambda: self.env.reset(seed=seed, options=options))
        info = dict(info)
        info["true_pose"] = self._observed(obs)
        return obs, info

    def step(self, action: int) -> Any:
        a = int(action)
        if not 0 <= a < len(self._actions):
            names = list(self.action_names)
            msg = f"{self.definition.source}: actions: no action index {a} ({names})"
            raise TaskFileError(msg)
        self._steps += 1
        try:  # as _call, without building the label every step
            obs, reward, terminated, truncated, info = self.env.step(self._actions[a])
        except DockrlError:
            raise
        except Exception as err:
            raise self._failed(f"step {self._steps}", err) from err
        info = dict(info)
        info["true_pose"] = self._observed(obs)
        outcome, reason = judge(self.definition, float(reward), terminated, truncated, info)
        if outcome is not None:
            info["outcome"], info["abort_reason"] = outcome, reason
            terminated = terminated or not truncated  # an info-key end or a reward success
        return obs, reward, bool(terminated), bool(truncated), info

    def close(self) -> None:
        self.env.close()


def judge(
    d: TaskDefinition, reward: float, terminated: bool, truncated: bool, info: Mapping[str, Any]
) -> tuple[str | None, str | None]:
    """(outcome, abort reason) after one step, or (None, None) while the episode goes on.

    Success first (``outcome.success``), then the ``info.<key>`` aborts, then
    ``terminated`` / ``truncated`` (named by ``[outcome.aborts]``, else by the event).
    """
    events = {"terminated": bool(terminated), "truncated": bool(truncated)}
    s = d.success
    if s == "reward":
        hit = d.reward_threshold is not None and reward >= d.reward_threshold
    elif s.startswith("info."):
        hit = bool(info.get(s[5:], False))
    else:
        hit = events[s]
    if hit:
        return "success", None
    for event, reason in d.aborts.items():
        if event.startswith("info.") and bool(info.get(event[5:], False)):
            return "aborted", reason
    for event in ("terminated", "truncated"):
        if events[event]:
            return "aborted", d.aborts.get(event, event)
    return None, None


@dataclass(frozen=True)
class TaskEnvFactory:
    """A picklable zero-argument factory of a task file's :class:`TaskEnv`."""

    definition: TaskDefinition

    @property
    def env_id(self) -> str:
        return GYM_PREFIX + self.definition.name

    def __call__(self) -> TaskEnv:
        return TaskEnv(self.definition)


def check_task(d: TaskDefinition) -> None:
    """Build the env once and read the state of a reset observation: a wrong env id,
    entry point, state path, hook or action is an error before anything runs."""
    env = TaskEnv(d)
    try:
        env.reset(seed=0)
    finally:
        env.close()


def task_record(d: TaskDefinition) -> dict[str, Any]:
    """:meth:`TaskDefinition.record` plus the Gymnasium and the env package's versions."""
    from importlib.metadata import PackageNotFoundError, version

    import gymnasium

    out = d.record()
    out["gymnasium_version"] = gymnasium.__version__
    label = d.entry_point or d.env_id or ""
    package = label.split(":")[0].split(".")[0] if ":" in label else ""
    if package and not package.endswith("py"):
        try:
            out["package_version"] = {package: version(package)}
        except PackageNotFoundError:
            out["package_version"] = {package: None}
    return out


def replay_prefix(
    env: TaskEnv,
    seed: int,
    actions: Sequence[int],
    states: Sequence[Sequence[float | None]],
    *,
    where: str = "",
    atol: float = 1e-9,
) -> tuple[Any, dict[str, Any]]:
    """Reach step ``len(actions)`` of a recorded episode again: ``reset(seed=seed)``,
    then its actions, checking every state against the recorded ``states`` (one per
    visited state: the start and after each action). Returns the observation and info
    there (where a take-over would start).

    A generic env cannot be put into a state, so this is how a take-over point is
    reached; an env that does not reproduce the recording (not deterministic under
    reset-with-seed + replay) is a :class:`~dockrl.errors.TaskFileError` naming the step.
    """
    d = env.definition
    if len(states) < len(actions) + 1:
        msg = f"{where}: replay: {len(states)} recorded states for {len(actions)} actions"
        raise TaskFileError(msg)
    obs, info = env.reset(seed=seed)
    for t in range(len(actions) + 1):
        got = env.to_state(obs)
        want = np.array([np.nan if v is None else v for v in states[t]], dtype=np.float64)
        same = got.shape == want.shape and np.allclose(got, want, atol=atol, equal_nan=True)
        if not same:
            msg = (
                f"{where}: {d.source}: env {d.env_label} is not deterministic under replay:"
                f" after reset(seed={seed}) and {t} recorded actions the state is"
                f" {got.tolist()}, the recording has {want.tolist()}"
            )
            raise TaskFileError(msg)
        if t == len(actions):
            break
        obs, _r, terminated, truncated, info = env.step(int(actions[t]))
        if (terminated or truncated) and t + 1 < len(actions):
            msg = f"{where}: {d.source}: replay: the episode ended at step {t + 1}, too early"
            raise TaskFileError(msg)
    return obs, info

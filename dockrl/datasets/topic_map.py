"""The TOML topic map: which MCAP topics and fields form a LeRobot frame.

The format is documented in ``docs/topic-map.md``. :func:`load_topic_map`
reads a file, :func:`parse_topic_map` a decoded TOML table; both raise
:class:`~dockrl.errors.TopicMapError` naming the file and key at fault.

>>> tm = parse_topic_map({
...     "fps": 10, "task": "dock",
...     "clock": {"topic": "/a"},
...     "state": {"topic": "/s", "fields": ["pose.d", "phi"]},
...     "action": {"topic": "/a", "field": "data", "names": ["F", "B"]},
... })
>>> tm.state.names, tm.state.max_age_ns, sorted(tm.topics())
(('d', 'phi'), 1000000000, ['/a', '/s'])
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dockrl.errors import TopicMapError

#: Default max age (seconds) of a joined topic.
DEFAULT_MAX_AGE = 1.0
NS = 1_000_000_000

_TOP_KEYS = {
    "fps",
    "task",
    "robot_type",
    "episodes",
    "clock",
    "state",
    "action",
    "cameras",
    "reward",
    "success",
}


@dataclass(frozen=True)
class FieldSource:
    """One field of one topic (reward, success, task)."""

    topic: str
    field: str


@dataclass(frozen=True)
class StateSource:
    """The state topic: scalar ``fields`` or one vector ``field``, with component names."""

    topic: str
    names: tuple[str, ...]
    fields: tuple[str, ...] | None
    field: str | None
    max_age_ns: int
    allow_nan: bool = False


@dataclass(frozen=True)
class ActionSource:
    """The action topic: a label / index into ``names``, or a numeric vector."""

    topic: str
    field: str
    names: tuple[str, ...]
    vector: bool
    max_age_ns: int


@dataclass(frozen=True)
class CameraSource:
    """One camera topic, stored as ``observation.images.<name>``."""

    name: str
    topic: str
    max_age_ns: int

    @property
    def key(self) -> str:
        """The dataset feature key of this camera."""
        return f"observation.images.{self.name}"


@dataclass(frozen=True)
class TopicMap:
    """A parsed topic map (see ``docs/topic-map.md``)."""

    fps: int
    state: StateSource
    action: ActionSource
    task: str | None = None
    task_source: FieldSource | None = None
    robot_type: str | None = None
    split: str = "file"
    marker_topic: str | None = None
    clock_topic: str | None = None
    rate_hz: float | None = None
    cameras: tuple[CameraSource, ...] = ()
    reward: FieldSource | None = None
    success: FieldSource | None = None
    source: str = "<topic map>"
    raw: dict[str, Any] = field(default_factory=dict, compare=False)

    def topics(self) -> set[str]:
        """Every topic the map reads."""
        out = {self.state.topic, self.action.topic, *(c.topic for c in self.cameras)}
        for opt in (self.reward, self.success, self.task_source):
            if opt is not None:
                out.add(opt.topic)
        if self.clock_topic is not None:
            out.add(self.clock_topic)
        if self.marker_topic is not None:
            out.add(self.marker_topic)
        return out

    @property
    def action_is_clock(self) -> bool:
        """True when the frames are clocked by the action topic itself."""
        return self.clock_topic == self.action.topic

    def to_dict(self) -> dict[str, Any]:
        """The map as given (JSON-able), for ``meta/dockrl.json``."""
        return dict(self.raw)


def _err(source: str, key: str, text: str) -> TopicMapError:
    return TopicMapError(f"{source}: {key}: {text}")


class _Table:
    """Typed access to one TOML table, with errors naming file and key."""

    def __init__(self, data: Any, source: str, prefix: str, allowed: set[str]) -> None:
        if not isinstance(data, Mapping):
            raise _err(source, prefix, f"expected a table, got {type(data).__name__}")
        self.data = data
        self.source = source
        self.prefix = prefix
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise _err(source, self.key(unknown[0]), f"unknown key (allowed: {sorted(allowed)})")

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def has(self, name: str) -> bool:
        return name in self.data

    def get(self, name: str, kind: type, default: Any = None, *, required: bool = False) -> Any:
        if name not in self.data:
            if required:
                raise _err(self.source, self.key(name), "missing")
            return default
        value = self.data[name]
        ok = isinstance(value, kind) and not (kind in (int, float) and isinstance(value, bool))
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value, ok = float(value), True
        if not ok:
            raise _err(self.source, self.key(name), f"expected {kind.__name__}, got {value!r}")
        return value

    def topic(self, name: str = "topic") -> str:
        value: str = self.get(name, str, required=True)
        if not value:
            raise _err(self.source, self.key(name), "empty topic name")
        return value

    def names(self, name: str, *, required: bool = True) -> tuple[str, ...] | None:
        value = self.get(name, list, required=required)
        if value is None:
            return None
        if not value or not all(isinstance(v, str) and v for v in value):
            raise _err(self.source, self.key(name), "expected a non-empty list of strings")
        if len(set(value)) != len(value):
            raise _err(self.source, self.key(name), f"duplicate names in {value}")
        return tuple(value)

    def max_age_ns(self) -> int:
        age: float = self.get("max_age", float, DEFAULT_MAX_AGE)
        if not math.isfinite(age) or age < 0:
            raise _err(self.source, self.key("max_age"), f"must be >= 0 seconds, got {age}")
        return round(age * NS)


def _field_source(data: Any, source: str, key: str) -> FieldSource:
    t = _Table(data, source, key, {"topic", "field"})
    return FieldSource(t.topic(), t.get("field", str, "data"))


def _state(data: Any, source: str) -> StateSource:
    t = _Table(data, source, "state", {"topic", "fields", "field", "names", "max_age", "allow_nan"})
    fields = t.names("fields", required=False)
    vector_field: str | None = t.get("field", str)
    if (fields is None) == (vector_field is None):
        raise _err(source, "state", "give exactly one of `fields` or `field` (+ `names`)")
    if fields is not None:
        if t.has("names"):
            raise _err(source, "state.names", "only with `field` (fields name themselves)")
        names = tuple(f.rsplit(".", 1)[-1] for f in fields)
        if len(set(names)) != len(names):
            raise _err(source, "state.fields", f"component names {list(names)} are not unique")
    else:
        names_opt = t.names("names")
        assert names_opt is not None  # required=True never returns None
        names = names_opt
    return StateSource(
        topic=t.topic(),
        names=names,
        fields=fields,
        field=vector_field,
        max_age_ns=t.max_age_ns(),
        allow_nan=t.get("allow_nan", bool, False),
    )


def _action(data: Any, source: str) -> ActionSource:
    t = _Table(data, source, "action", {"topic", "field", "names", "vector", "max_age"})
    names = t.names("names")
    assert names is not None
    return ActionSource(
        topic=t.topic(),
        field=t.get("field", str, "data"),
        names=names,
        vector=t.get("vector", bool, False),
        max_age_ns=t.max_age_ns(),
    )


def _cameras(data: Any, source: str) -> tuple[CameraSource, ...]:
    if data is None:
        return ()
    if not isinstance(data, Mapping):
        raise _err(source, "cameras", "expected a table of [cameras.<name>] tables")
    out = []
    for name in data:
        if not name.replace("_", "").replace("-", "").isalnum():
            raise _err(source, f"cameras.{name}", "camera names are letters, digits, _ and -")
        t = _Table(data[name], source, f"cameras.{name}", {"topic", "max_age"})
        out.append(CameraSource(name, t.topic(), t.max_age_ns()))
    return tuple(out)


def _split(data: Any, source: str) -> tuple[str, str | None]:
    if data is None:
        return "file", None
    t = _Table(data, source, "episodes", {"split", "topic"})
    split: str = t.get("split", str, "file")
    parsers: dict[str, Callable[[], str | None]] = {
        "file": lambda: None,
        "marker": t.topic,
    }
    if split not in parsers:
        raise _err(source, "episodes.split", f"expected one of {sorted(parsers)}, got {split!r}")
    topic = parsers[split]()
    if split == "file" and t.has("topic"):
        raise _err(source, "episodes.topic", 'only with split = "marker"')
    return split, topic


def _clock(data: Any, source: str) -> tuple[str | None, float | None]:
    if data is None:
        raise _err(source, "clock", "missing ([clock] topic = ... or rate_hz = ...)")
    t = _Table(data, source, "clock", {"topic", "rate_hz"})
    if t.has("topic") == t.has("rate_hz"):
        raise _err(source, "clock", "give exactly one of `topic` or `rate_hz`")
    if t.has("topic"):
        return t.topic(), None
    rate: float = t.get("rate_hz", float)
    if not math.isfinite(rate) or rate <= 0 or rate > 10_000:
        raise _err(source, "clock.rate_hz", f"must be in (0, 10000], got {rate}")
    return None, rate


def parse_topic_map(data: Any, source: str = "<topic map>") -> TopicMap:
    """Parse a decoded TOML topic map; ``source`` names it in errors."""
    top = _Table(data, source, "", _TOP_KEYS)
    fps: int = top.get("fps", int, required=True)
    if not 0 < fps <= 1000:
        raise _err(source, "fps", f"must be in 1..1000, got {fps}")
    task: str | None = None
    task_source: FieldSource | None = None
    raw_task = data.get("task")
    if raw_task is None:
        raise _err(source, "task", 'missing (task = "..." or [task] topic = ...)')
    if isinstance(raw_task, str):
        task = raw_task
        if not task:
            raise _err(source, "task", "empty task string")
    else:
        task_source = _field_source(raw_task, source, "task")
    split, marker = _split(data.get("episodes"), source)
    clock_topic, rate = _clock(data.get("clock"), source)
    if "state" not in data:
        raise _err(source, "state", "missing")
    if "action" not in data:
        raise _err(source, "action", "missing")
    return TopicMap(
        fps=fps,
        state=_state(data["state"], source),
        action=_action(data["action"], source),
        task=task,
        task_source=task_source,
        robot_type=top.get("robot_type", str),
        split=split,
        marker_topic=marker,
        clock_topic=clock_topic,
        rate_hz=rate,
        cameras=_cameras(data.get("cameras"), source),
        reward=None if "reward" not in data else _field_source(data["reward"], source, "reward"),
        success=None
        if "success" not in data
        else _field_source(data["success"], source, "success"),
        source=source,
        raw=dict(data),
    )


def load_topic_map(path: str | Path) -> TopicMap:
    """Read and parse a topic map TOML file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as err:
        msg = f"{path}: no such topic map file"
        raise TopicMapError(msg) from err
    except (OSError, UnicodeDecodeError) as err:
        msg = f"{path}: cannot read topic map: {err}"
        raise TopicMapError(msg) from err
    except tomllib.TOMLDecodeError as err:
        msg = f"{path}: invalid TOML: {err}"
        raise TopicMapError(msg) from err
    return parse_topic_map(data, str(path))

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
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from dockrl.datasets.recordings.limits import Limits, limits_from_table
from dockrl.errors import TopicMapError
from dockrl.io.table import Table
from dockrl.io.tomlio import read_toml_file

#: Default max age (seconds) of a joined topic.
DEFAULT_MAX_AGE = 1.0
NS = 1_000_000_000

_TOP_KEYS = {
    "fps",
    "ros_distro",
    "typestore_types",
    "cdr_little_endian",
    "task",
    "robot_type",
    "episodes",
    "clock",
    "state",
    "action",
    "cameras",
    "reward",
    "success",
    "environment_state",
    "limits",
}


@dataclass(frozen=True)
class FieldSource:
    """One field of one topic (reward, success, task)."""

    topic: str
    field: str


@dataclass(frozen=True)
class VectorPart:
    """One topic's components of a vector (state or vector action).

    ``fields``: one scalar field per component; or ``field``: one array field
    with ``len(names)`` values (a scalar gives one component), selected by the
    parallel name array ``by_name`` when given. ``names`` are the component
    names in the dataset (after the part's ``rename`` and ``prefix``);
    ``lookup`` the names looked up in ``by_name`` when they differ.
    """

    topic: str
    names: tuple[str, ...]
    fields: tuple[str, ...] | None
    field: str | None
    max_age_ns: int
    by_name: str | None = None
    lookup: tuple[str, ...] | None = None


@dataclass(frozen=True)
class StateSource:
    """The state: one or several topics' components, concatenated in order."""

    parts: tuple[VectorPart, ...]
    allow_nan: bool = False
    dtype: str = "float32"

    @property
    def names(self) -> tuple[str, ...]:
        """Every component name, in order."""
        return tuple(n for p in self.parts for n in p.names)

    @property
    def topic(self) -> str:
        """The (first) state topic."""
        return self.parts[0].topic

    @property
    def fields(self) -> tuple[str, ...] | None:
        """The (first) part's scalar fields."""
        return self.parts[0].fields

    @property
    def field(self) -> str | None:
        """The (first) part's vector field."""
        return self.parts[0].field

    @property
    def max_age_ns(self) -> int:
        """The (first) part's max age."""
        return self.parts[0].max_age_ns


@dataclass(frozen=True)
class ActionSource:
    """The action: a label / index into ``labels`` (one part), or a numeric vector.

    A label action is written as the command vector each label stands for
    (``commands``, one row per label, components ``command_names``; without
    them the label's one-hot vector) plus the label's index (docs/datasets.md).
    """

    parts: tuple[VectorPart, ...]
    vector: bool
    allow_nan: bool = False
    dtype: str = "float32"
    commands: tuple[tuple[float, ...], ...] | None = None
    command_names: tuple[str, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        """The action names (discrete) or the vector's component names."""
        return tuple(n for p in self.parts for n in p.names)

    @property
    def vector_names(self) -> tuple[str, ...]:
        """The components of the written ``action`` vector."""
        if self.vector:
            return self.names
        return self.command_names if self.commands is not None else self.names

    def command_table(self) -> tuple[tuple[float, ...], ...]:
        """Per label (in ``names`` order) its command vector (one-hot without ``commands``)."""
        if self.commands is not None:
            return self.commands
        n = len(self.names)
        return tuple(tuple(1.0 if i == j else 0.0 for j in range(n)) for i in range(n))

    @property
    def topic(self) -> str:
        """The (first) action topic."""
        return self.parts[0].topic

    @property
    def field(self) -> str:
        """The (first) part's field (the label field of a discrete action)."""
        return self.parts[0].field or ""

    @property
    def max_age_ns(self) -> int:
        """The (first) part's max age."""
        return self.parts[0].max_age_ns


@dataclass(frozen=True)
class CameraSource:
    """One camera topic, stored as ``observation.images.<name>``."""

    name: str
    topic: str
    max_age_ns: int
    #: keep a compressed-video topic's packets as they are, where they are the frames
    passthrough: bool = True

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
    ros_distro: str | None = None
    #: ROS 2 types decoded from the ``ros_distro`` typestore, never the recording's definition
    typestore_types: tuple[str, ...] = ()
    #: mapped ROS 2 topics decoded little-endian whatever their CDR header says
    cdr_little_endian: tuple[str, ...] = ()
    #: write ``observation.environment_state`` (= the state) when there is no camera
    environment_state: bool = False
    #: the column layout ingest writes (not a TOML key): 3, or 2 to append to a dataset
    #: written before issue 23 (``dockrl.datasets.lerobot.layout``)
    layout: int = 3
    #: caps on declared chunk sizes and image pixels (``[limits]``)
    limits: Limits = field(default_factory=Limits)

    @property
    def order(self) -> str:
        """The reading order: ``file`` for ``split = "clock_reset"``, else ``log_time``."""
        return "file" if self.split == "clock_reset" else "log_time"

    def frame_topics(self) -> set[str]:
        """The topics a frame is built from (each must have messages)."""
        out = {p.topic for p in (*self.state.parts, *self.action.parts)}
        out.update(c.topic for c in self.cameras)
        for topic in (self.clock_topic, self.marker_topic):
            if topic is not None:
                out.add(topic)
        if self.task_source is not None:
            out.add(self.task_source.topic)
        return out

    def topics(self) -> set[str]:
        """Every topic the map reads."""
        out = self.frame_topics()
        for opt in (self.reward, self.success):
            if opt is not None:
                out.add(opt.topic)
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


class _Table(Table):
    """One table of a topic map (:class:`dockrl.io.table.Table`), with its topic helpers."""

    def __init__(self, data: Any, source: str, prefix: str, allowed: set[str]) -> None:
        super().__init__(data, source, prefix, allowed, TopicMapError)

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


_PART_KEYS = {"topic", "fields", "field", "names", "by_name", "max_age", "prefix", "rename"}


def _renamed(t: _Table, names: tuple[str, ...]) -> tuple[str, ...]:
    """``names`` after the part's ``rename = {old = "new"}``, then its ``prefix``."""
    rename = t.data.get("rename", {})
    if not isinstance(rename, Mapping):
        raise _err(t.source, t.key("rename"), f'expected a table {{old = "new"}}, got {rename!r}')
    for old, new in rename.items():
        if old not in names:
            raise _err(
                t.source, t.key(f"rename.{old}"), f"no component {old!r} (names: {list(names)})"
            )
        if not isinstance(new, str) or not new:
            raise _err(
                t.source, t.key(f"rename.{old}"), f"expected a non-empty string, got {new!r}"
            )
    prefix: str = t.get("prefix", str, "")
    out = tuple(prefix + rename.get(n, n) for n in names)
    if len(set(out)) != len(out):
        dupes = sorted({n for n in out if out.count(n) > 1})
        raise _err(t.source, t.key("rename"), f"component names {dupes} appear twice after rename")
    return out


def _part(t: _Table, *, path_names: bool) -> VectorPart:
    """One vector part of a table (``fields`` | ``field`` + ``names`` [+ ``by_name``]),
    its component names renamed (``rename``) and prefixed (``prefix``); with
    ``path_names`` (an action) a ``field`` without ``names`` is one component named
    by the field path (a scalar)."""
    fields = t.names("fields", required=False)
    vector_field: str | None = t.get("field", str)
    if (fields is None) == (vector_field is None):
        raise _err(t.source, t.prefix, "give exactly one of `fields` or `field` (+ `names`)")
    by_name: str | None = t.get("by_name", str)
    given = t.names("names", required=False)
    if fields is not None:
        if by_name is not None:
            raise _err(t.source, t.key("by_name"), "only with `field` (an array field)")
        short = tuple(f.rsplit(".", 1)[-1] for f in fields)
        # the last path part names a component, unless two share it: then the full paths
        names = given or (fields if path_names or len(set(short)) < len(short) else short)
        if len(names) != len(fields):
            raise _err(t.source, t.key("names"), f"expected {len(fields)} names (one per field)")
        if len(set(names)) != len(names):
            key = t.key("fields")
            raise _err(t.source, key, f"component names {list(names)} are not unique (give names)")
    else:
        if given is None and (not path_names or by_name is not None):
            raise _err(t.source, t.key("names"), "missing (one name per component of `field`)")
        names = given or (str(vector_field),)
    out = _renamed(t, names)
    return VectorPart(
        topic=t.topic(),
        names=out,
        fields=fields,
        field=vector_field,
        max_age_ns=t.max_age_ns(),
        by_name=by_name,
        lookup=names if by_name is not None and out != names else None,
    )


def _sources(t: _Table, *, path_names: bool) -> tuple[VectorPart, ...]:
    """The parts of ``[[<table>.sources]]`` (no part keys beside it)."""
    for key in sorted(_PART_KEYS):
        if t.has(key):
            raise _err(t.source, t.key(key), "not with `sources` (give it per source)")
    items = t.get("sources", list)
    if not items:
        raise _err(t.source, t.key("sources"), "expected a non-empty list of [[sources]] tables")
    parts = tuple(
        _part(_Table(item, t.source, f"{t.key('sources')}[{i}]", _PART_KEYS), path_names=path_names)
        for i, item in enumerate(items)
    )
    names = [n for p in parts for n in p.names]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise _err(t.source, t.key("sources"), f"component names {dupes} appear twice (rename)")
    return parts


#: ``dtype`` of a numeric vector (float64 keeps e.g. GPS coordinates exact).
VECTOR_DTYPES = ("float32", "float64")


def _dtype(t: _Table) -> str:
    dtype: str = t.get("dtype", str, "float32")
    if dtype not in VECTOR_DTYPES:
        raise _err(
            t.source, t.key("dtype"), f"expected one of {list(VECTOR_DTYPES)}, got {dtype!r}"
        )
    return dtype


def _state(data: Any, source: str) -> StateSource:
    t = _Table(data, source, "state", {*_PART_KEYS, "allow_nan", "sources", "dtype"})
    parts = _sources(t, path_names=False) if t.has("sources") else (_part(t, path_names=False),)
    return StateSource(parts=parts, allow_nan=t.get("allow_nan", bool, False), dtype=_dtype(t))


def _commands(
    t: _Table, labels: tuple[str, ...]
) -> tuple[tuple[tuple[float, ...], ...] | None, tuple[str, ...]]:
    """``commands`` (label -> vector, every label once) and ``command_names``."""
    if not t.has("commands"):
        if t.has("command_names"):
            raise _err(t.source, "action.command_names", "only with `commands`")
        return None, ()
    table = t.get("commands", dict)
    names = t.names("command_names")
    assert names is not None  # required=True never returns None
    if sorted(table) != sorted(labels):
        raise _err(t.source, "action.commands", f"needs one vector per label {list(labels)}")
    rows = []
    for label in labels:
        row = table[label]
        ok = isinstance(row, list) and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in row
        )
        if not ok or len(row) != len(names):
            raise _err(
                t.source,
                f"action.commands.{label}",
                f"expected {len(names)} finite numbers (command_names {list(names)}), got {row!r}",
            )
        rows.append(tuple(float(v) for v in row))
    return tuple(rows), names


def _action(data: Any, source: str) -> ActionSource:
    t = _Table(
        data,
        source,
        "action",
        {*_PART_KEYS, "vector", "sources", "allow_nan", "dtype", "commands", "command_names"},
    )
    vector: bool | None = t.get("vector", bool)
    numeric = {"allow_nan": t.get("allow_nan", bool, False), "dtype": _dtype(t)}
    if (t.has("sources") or t.has("fields") or vector) and t.has("commands"):
        raise _err(source, "action.commands", "only for a label action (names = [...])")
    if t.has("sources") or t.has("fields"):
        what = "sources" if t.has("sources") else "fields"
        if vector is False:
            raise _err(source, "action.vector", f"`{what}` make a vector action (drop vector)")
        parts = _sources(t, path_names=True) if t.has("sources") else (_part(t, path_names=True),)
        return ActionSource(parts=parts, vector=True, **numeric)
    if vector:
        if not t.has("field"):
            t.data = {**t.data, "field": "data"}  # the default field, as for labels
        return ActionSource(parts=(_part(t, path_names=True),), vector=True, **numeric)
    for key in ("by_name", "allow_nan", "dtype", "prefix", "rename"):
        if t.has(key):
            raise _err(source, f"action.{key}", "only for a vector action (vector = true)")
    labels = t.names("names")
    assert labels is not None  # required=True never returns None
    part = VectorPart(
        topic=t.topic(),
        names=labels,
        fields=None,
        field=t.get("field", str, "data"),
        max_age_ns=t.max_age_ns(),
    )
    commands, command_names = _commands(t, labels)
    return ActionSource(parts=(part,), vector=False, commands=commands, command_names=command_names)


def _cameras(data: Any, source: str) -> tuple[CameraSource, ...]:
    if data is None:
        return ()
    if not isinstance(data, Mapping):
        raise _err(source, "cameras", "expected a table of [cameras.<name>] tables")
    out = []
    for name in data:
        if not name.replace("_", "").replace("-", "").isalnum():
            raise _err(source, f"cameras.{name}", "camera names are letters, digits, _ and -")
        t = _Table(data[name], source, f"cameras.{name}", {"topic", "max_age", "passthrough"})
        out.append(
            CameraSource(name, t.topic(), t.max_age_ns(), bool(t.get("passthrough", bool, True)))
        )
    return tuple(out)


def _split(data: Any, source: str) -> tuple[str, str | None]:
    if data is None:
        return "file", None
    t = _Table(data, source, "episodes", {"split", "topic"})
    split: str = t.get("split", str, "file")
    parsers: dict[str, Callable[[], str | None]] = {
        "file": lambda: None,
        "marker": t.topic,
        "clock_reset": lambda: None,
    }
    if split not in parsers:
        raise _err(source, "episodes.split", f"expected one of {sorted(parsers)}, got {split!r}")
    topic = parsers[split]()
    if split != "marker" and t.has("topic"):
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
    tmap = TopicMap(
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
        ros_distro=_ros_distro(top),
        typestore_types=_typestore_types(top),
        environment_state=top.get("environment_state", bool, False),
        limits=limits_from_table(data.get("limits"), source),
    )
    little = _cdr_little_endian(top, tmap.topics())
    return replace(tmap, cdr_little_endian=little) if little else tmap


def _cdr_little_endian(top: _Table, mapped: set[str]) -> tuple[str, ...]:
    """``cdr_little_endian``: mapped topics (a list of unique names; may be empty)."""
    if not top.get("cdr_little_endian", list, []):
        return ()
    topics = top.names("cdr_little_endian") or ()
    for topic in topics:
        if topic not in mapped:
            raise _err(
                top.source,
                "cdr_little_endian",
                f"topic {topic!r} is not mapped (mapped topics: {sorted(mapped)})",
            )
    return topics


def _ros_distro(top: _Table) -> str | None:
    from dockrl.datasets.recordings.ros2_schemas import ROS2_DISTROS

    distro: str | None = top.get("ros_distro", str)
    if distro is not None and distro not in ROS2_DISTROS:
        raise _err(
            top.source, "ros_distro", f"expected one of {list(ROS2_DISTROS)}, got {distro!r}"
        )
    return distro


def _typestore_types(top: _Table) -> tuple[str, ...]:
    from dockrl.datasets.recordings.ros2_schemas import valid_type_name

    names: list[Any] = top.get("typestore_types", list, [])
    for name in names:
        if not isinstance(name, str) or not valid_type_name(name):
            raise _err(
                top.source,
                "typestore_types",
                f"expected ROS 2 message type names like 'pkg/msg/Type', got {name!r}",
            )
    return tuple(names)


def load_topic_map(path: str | Path) -> TopicMap:
    """Read and parse a topic map TOML file."""
    data = read_toml_file(path, "topic map", TopicMapError)
    return parse_topic_map(data, str(path))

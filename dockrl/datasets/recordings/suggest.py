"""A commented topic-map skeleton guessed from recordings (``dockrl inspect --suggest-map``).

Guesses by message type (and topic name): image types become cameras;
``JointState`` / ``Odometry`` / pose types state candidates, with their
numeric fields listed one per line; ``Twist`` / ``Joy`` / ``String`` /
command-named topics action candidates; the clock is the action topic
(commands are events). Every guess is marked ``GUESS`` for the user to
confirm; the skeleton is a valid topic map as written, and stays one when
whole lines (a field, a ``[section]`` with its keys) are deleted.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dockrl.datasets.recordings.inspect import RecordingSummary, TopicSummary
from dockrl.datasets.recordings.open import open_recording
from dockrl.errors import DockrlError, SourceError

CAMERA_TYPES = {"Image", "CompressedImage", "RawImage"}
STATE_TYPES = {
    "JointState",
    "Odometry",
    "Pose",
    "PoseStamped",
    "PoseWithCovarianceStamped",
    "Pose2D",
    "PoseInFrame",
    "TransformStamped",
    "Imu",
    "Vector3Stamped",
    "Point",
    "PointStamped",
}
ACTION_TYPES = {"Twist", "TwistStamped", "Joy", "String", "Int32", "Int64"}
ACTION_WORDS = ("cmd", "command", "action", "teleop", "joy")
#: Labels of a String action topic read at most from this many messages.
LABEL_SCAN = 2000
MAX_ARRAY = 64


@dataclass
class Candidate:
    """One decodable topic with its numeric fields."""

    topic: TopicSummary
    scalars: list[str] = field(default_factory=list)
    arrays: dict[str, int] = field(default_factory=dict)
    names: dict[str, list[str]] = field(default_factory=dict)
    labels: list[str] = field(default_factory=list)

    @property
    def short_type(self) -> str:
        """``Twist`` of ``geometry_msgs/msg/Twist`` (or of ``foxglove.Twist``)."""
        return self.topic.type.replace(".", "/").rsplit("/", 1)[-1]


def _children(obj: Any) -> list[tuple[str, Any]] | None:
    if isinstance(obj, dict):
        return list(obj.items())
    descriptor = getattr(obj, "DESCRIPTOR", None)
    if descriptor is not None and hasattr(descriptor, "fields"):
        return [(f.name, getattr(obj, f.name)) for f in descriptor.fields]
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return [(f.name, getattr(obj, f.name)) for f in dataclasses.fields(obj)]
    slots = getattr(type(obj), "__slots__", None)
    if isinstance(slots, (list, tuple)) and slots:
        return [(s, getattr(obj, s)) for s in slots if hasattr(obj, s)]
    return None


#: Path parts of time stamps and bookkeeping, never suggested as components.
SKIP_PARTS = {"header", "stamp", "sec", "nsec", "nanosec", "seq", "timestamp", "covariance"}


def _walk(obj: Any, prefix: str, cand: Candidate, depth: int = 0) -> None:
    if depth > 6:
        return
    for name, value in _children(obj) or []:
        path = f"{prefix}{name}"
        if name in SKIP_PARTS or name.endswith("_covariance"):
            continue
        if isinstance(value, bool) or value is None or isinstance(value, (bytes, bytearray)):
            continue
        if isinstance(value, (int, float, np.integer, np.floating)):
            cand.scalars.append(path)
        elif isinstance(value, str):
            continue
        elif isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
            if 0 < value.size <= MAX_ARRAY and value.ndim == 1:
                cand.arrays[path] = int(value.size)
        elif isinstance(value, (list, tuple)) or (
            hasattr(value, "__len__") and not _children(value)
        ):
            items = list(value)
            if items and all(isinstance(v, str) for v in items):
                cand.names[path] = [str(v) for v in items]
            elif 0 < len(items) <= MAX_ARRAY and all(
                isinstance(v, (int, float, np.number)) and not isinstance(v, bool) for v in items
            ):
                cand.arrays[path] = len(items)
        else:
            _walk(value, f"{path}.", cand, depth + 1)


def _candidates(
    paths: Sequence[Path], summaries: Sequence[RecordingSummary], distro: str | None
) -> Iterator[Candidate]:
    """Decode the first message of every topic; yield what can be mapped."""
    seen: set[str] = set()
    for path, summary in zip(paths, summaries, strict=True):
        wanted = [t for t in summary.topics if t.count > 0 and t.topic not in seen]
        if not wanted:
            continue
        with open_recording(path, ros_distro=distro) as rec:
            for t in wanted:
                cand = Candidate(t)
                try:
                    first = next(iter(rec.iter_messages([t.topic])))
                    _walk(first.decode(), "", cand)
                    if cand.short_type == "String":
                        cand.labels = _labels(rec.iter_messages([t.topic]))
                except (DockrlError, StopIteration):
                    continue  # undecodable: not suggested
                seen.add(t.topic)
                yield cand


def _labels(messages: Iterator[Any]) -> list[str]:
    out: list[str] = []
    for k, msg in enumerate(messages):
        if k >= LABEL_SCAN:
            break
        value = getattr(msg.decode(), "data", None)
        if isinstance(value, str) and value and value not in out:
            out.append(value)
    return out


def _role(c: Candidate) -> str | None:
    kind = c.short_type
    if kind in CAMERA_TYPES or kind.endswith("Image"):
        return "camera"
    if not (c.scalars or c.arrays or c.labels):
        return None  # nothing but stamps and strings
    if kind in ACTION_TYPES or any(w in c.topic.topic.lower() for w in ACTION_WORDS):
        return "action"
    return "state" if kind in STATE_TYPES else "other"


def _action_rank(c: Candidate) -> tuple[int, int]:
    order = ("Twist", "TwistStamped", "Joy", "String")
    kind = c.short_type
    return (order.index(kind) if kind in order else len(order), -c.topic.count)


def _q(text: str) -> str:
    return json.dumps(text)


def _list_lines(key: str, values: Sequence[str]) -> list[str]:
    return [f"{key} = [", *(f"  {_q(v)}," for v in values), "]"]


def _describe(c: Candidate) -> str:
    rate = c.topic.rate_hz
    hz = f", {rate:.1f} Hz" if rate is not None else ""
    return f"{c.topic.type} on {c.topic.topic}, {c.topic.count} msgs{hz}"


def _vector_lines(c: Candidate, *, action: bool) -> list[str]:
    """``topic`` + the fields of a vector (state or vector action) candidate."""
    lines = [f"topic = {_q(c.topic.topic)}"]
    joint = next((n for n in c.names if n.endswith("name")), None)
    array = next((a for a in ("position", "axes") if a in c.arrays), None)
    if joint is not None and "position" in c.arrays and c.names[joint]:
        lines += ['field = "position"', f"by_name = {_q(joint)}"]
        lines += _list_lines("names", c.names[joint])
    elif array is not None and not c.scalars:
        lines.append(f"field = {_q(array)}")
        lines += _list_lines("names", [f"{array}{i}" for i in range(c.arrays[array])])
    elif c.scalars:
        lines += _list_lines("fields", c.scalars)
    else:
        name, size = next(iter(c.arrays.items()))
        lines.append(f"field = {_q(name)}")
        lines += _list_lines("names", [f"{name}{i}" for i in range(size)])
    if action and not any(line.startswith("fields") for line in lines):
        lines.append("vector = true")
    return lines


def _max_age(c: Candidate) -> float:
    rate = c.topic.rate_hz
    return 1.0 if not rate else max(0.05, round(min(1.0, 3.0 / rate), 2))


def _byte_order_lines(used: Sequence[Candidate]) -> list[str]:
    """A commented ``cdr_little_endian`` for suggested topics whose CDR header says
    big-endian (a writer bug when their payload is little-endian)."""
    big = sorted({c.topic.topic for c in used if c.topic.big_endian})
    if not big:
        return []
    return [
        "# GUESS: the CDR headers of these topics say big-endian (rare in ROS 2); if their",
        "# decoded values look wrong (e.g. 1e185), uncomment to decode them little-endian:",
        f"# cdr_little_endian = [{', '.join(_q(t) for t in big)}]",
    ]


def suggest_map(
    paths: Sequence[Path], summaries: Sequence[RecordingSummary], *, ros_distro: str | None = None
) -> str:
    """The commented topic-map skeleton (TOML text) for ``paths``."""
    cands = list(_candidates(paths, summaries, ros_distro))
    by_role: dict[str, list[Candidate]] = {"camera": [], "state": [], "action": [], "other": []}
    for c in cands:
        role = _role(c)
        if role is not None:
            by_role[role].append(c)
    actions = sorted(by_role["action"], key=_action_rank) or by_role["other"]
    states = [c for c in by_role["state"] + by_role["other"] if c not in actions[:1]]
    states.sort(key=lambda c: (c not in by_role["state"], -c.topic.count))
    if not actions and not states:
        msg = f"{paths[0]}: no decodable topic with numeric or label fields to suggest a map from"
        raise SourceError(msg)
    note = ""
    if not actions:  # no command topic: the state topic's velocities (Odometry's twist), if any
        base = states[0]
        twist = [f for f in base.scalars if ".twist." in f".{f}"]
        actions = [dataclasses.replace(base, scalars=twist or base.scalars)]
        note = "  # GUESS: no command topic found; the state topic's own values"
    action = actions[0]
    state = states[0] if states else action
    discrete = action.short_type == "String" and bool(action.labels)
    if action.short_type == "String" and not action.labels:
        action = next((c for c in actions if c.short_type != "String"), state)
    event_rate = action.topic.rate_hz
    fps = max(1, min(1000, round(event_rate))) if event_rate else 10
    out = [
        "# dockrl topic map suggested by `dockrl inspect --suggest-map` from:",
        *(f"#   {p}" for p in paths),
        "# Every guess is marked GUESS: confirm it, and delete what does not apply (a field's",
        "# line, or a [section] with its keys). Format: docs/topic-map.md.",
        f"fps = {fps}  # GUESS: frame rate in info.json (clock topic ~{event_rate or 0:.1f} Hz)",
        'task = "describe the task"  # GUESS: a constant task string',
        *_byte_order_lines([action, state, *by_role["camera"]]),
        "",
        "[clock]",
        f"topic = {_q(action.topic.topic)}  # GUESS: one frame per command message",
        f"# rate_hz = {fps}  # or frames at a fixed rate (instead of topic)",
        "",
        f"[state]  # GUESS ({_describe(state)}): keep the fields you need",
        *_vector_lines(state, action=False),
        f"max_age = {_max_age(state)}  # seconds",
    ]
    for other in states[1:6]:
        out.append(f"# other state candidate: {_describe(other)}")
    out += ["", f"[action]  # GUESS ({_describe(action)}){note}"]
    if discrete:
        out += [f"topic = {_q(action.topic.topic)}", 'field = "data"']
        out += _list_lines("names", action.labels)
    else:
        out += _vector_lines(action, action=True)
    for other in actions[1:6]:
        out.append(f"# other action candidate: {_describe(other)}")
    for cam in by_role["camera"]:
        name = "".join(ch if ch.isalnum() else "_" for ch in cam.topic.topic.strip("/")) or "cam"
        out += ["", f"[cameras.{name}]  # GUESS ({_describe(cam)})"]
        out += [f"topic = {_q(cam.topic.topic)}", f"max_age = {_max_age(cam)}"]
    return "\n".join(out) + "\n"

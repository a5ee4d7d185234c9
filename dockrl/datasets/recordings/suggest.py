"""A commented topic-map skeleton guessed from recordings (``dockrl inspect --suggest-map``).

Image types become cameras; the state, the action and the clock are chosen
by the tele-operation conventions of
:mod:`~dockrl.datasets.recordings.suggest_roles` (commands for the action,
observations for the state, actual over desired, a busy topic as the clock,
leader / follower arm pairs as prefixed sources), their numeric fields listed
one per line. Every guess is marked ``GUESS`` with its reason for the user to
confirm; the skeleton is a valid topic map as written, and stays one when
whole lines (a field, a ``[section]`` with its keys) are deleted. A topic whose
first message cannot be decoded, or that has none, is never suggested.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dockrl.datasets.recordings.inspect import RecordingSummary
from dockrl.datasets.recordings.open import open_recording
from dockrl.datasets.recordings.suggest_roles import (
    Candidate,
    Choice,
    choose,
    prefer_paths,
    usable,
)
from dockrl.errors import DockrlError, SourceError

CAMERA_TYPES = {"Image", "CompressedImage", "RawImage", "CompressedVideo"}
#: Labels of a String action topic read at most from this many messages.
LABEL_SCAN = 2000
MAX_ARRAY = 64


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
                except (DockrlError, StopIteration, ValueError, TypeError, AttributeError):
                    continue  # undecodable (or a shape the walk cannot read): not suggested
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


def _is_camera(c: Candidate) -> bool:
    kind = c.short_type
    return kind in CAMERA_TYPES or kind.endswith("Image")


def _q(text: str) -> str:
    return json.dumps(text)


def _list_lines(key: str, values: Sequence[str]) -> list[str]:
    return [f"{key} = [", *(f"  {_q(v)}," for v in values), "]"]


def _describe(c: Candidate) -> str:
    rate = c.topic.rate_hz
    hz = f", {rate:.1f} Hz" if rate is not None else ""
    return f"{c.topic.type} on {c.topic.topic}, {c.topic.count} msgs{hz}"


#: Array fields read by a parallel name array, in order of preference per role.
_NAMED_ARRAYS = {False: ("position", "positions"), True: ("position", "positions", "velocity")}


def _vector_lines(c: Candidate, *, action: bool) -> list[str]:
    """``topic`` + the fields of a vector (state or vector action) candidate (one with
    numeric fields: :func:`~dockrl.datasets.recordings.suggest_roles.usable`); set-point
    paths left out of a state and measured ones out of an action where others exist."""
    lines = [f"topic = {_q(c.topic.topic)}"]
    scalars = prefer_paths(c.scalars, action=action)
    arrays = {k: c.arrays[k] for k in prefer_paths(list(c.arrays), action=action)}
    joint = next(
        (n for n in c.names if n.rsplit(".", 1)[-1] in ("name", "names", "joint_names")), None
    )
    named = [a for a in arrays if a.rsplit(".", 1)[-1] in _NAMED_ARRAYS[action]]
    if joint is not None and named and len(c.names[joint]) == arrays[named[0]]:
        lines += [f"field = {_q(named[0])}", f"by_name = {_q(joint)}"]
        lines += _list_lines("names", c.names[joint])
    elif scalars and not (named and len(scalars) < 2):
        lines += _list_lines("fields", scalars)
    elif arrays:
        name = named[0] if named else next(iter(arrays))
        lines.append(f"field = {_q(name)}")
        last = name.rsplit(".", 1)[-1]
        lines += _list_lines("names", [f"{last}{i}" for i in range(arrays[name])])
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


def _part_lines(table: str, parts: list[Candidate], choice: Choice, *, action: bool) -> list[str]:
    """One ``[table]`` (one part) or ``[[table.sources]]`` (an arm group, prefixed)."""
    clock = choice.clock.topic.topic
    if len(parts) == 1:
        c = parts[0]
        out = _vector_lines(c, action=action)
        if c.topic.topic != clock or not action:
            out.append(f"max_age = {_max_age(c)}  # seconds")
        return out
    out = []
    for c in parts:
        out += ["", f"[[{table}.sources]]  # GUESS ({_describe(c)})"]
        out += [ln for ln in _vector_lines(c, action=action) if ln != "vector = true"]
        out.append(
            f"prefix = {_q(choice.prefixes.get(c.topic.topic, ''))}  # GUESS: tells the arms apart"
        )
        out.append(f"max_age = {_max_age(c)}  # seconds")
    return out


def suggest_map(
    paths: Sequence[Path],
    summaries: Sequence[RecordingSummary],
    *,
    ros_distro: str | None = None,
    state_topic: str | None = None,
    action_topic: str | None = None,
) -> str:
    """The commented topic-map skeleton (TOML text) for ``paths``; ``state_topic`` /
    ``action_topic`` fix a role instead of guessing it (the only way both are one topic
    when the recording has a command topic)."""
    cands = list(_candidates(paths, summaries, ros_distro))
    cameras = [c for c in cands if _is_camera(c)]
    choice = choose(
        [c for c in cands if not _is_camera(c)], state_topic=state_topic, action_topic=action_topic
    )
    if choice is None:
        msg = (
            f"{paths[0]}: no decodable topic with numeric fields to suggest a map from "
            "(a state needs numbers; text-only topics cannot make one)"
        )
        raise SourceError(msg)
    action, state = choice.actions[0], choice.states[0]
    discrete = action.short_type == "String" and bool(action.labels)
    rate = choice.clock.topic.rate_hz
    fps = max(1, min(1000, round(rate))) if rate else 10
    out = [
        "# dockrl topic map suggested by `dockrl inspect --suggest-map` from:",
        *(f"#   {p}" for p in paths),
        "# Every guess is marked GUESS: confirm it, and delete what does not apply (a field's",
        "# line, or a [section] with its keys). Format: docs/topic-map.md.",
        f"fps = {fps}  # GUESS: frame rate in info.json (clock topic ~{rate or 0:.1f} Hz)",
        'task = "describe the task"  # GUESS: a constant task string',
        *_byte_order_lines([*choice.actions, *choice.states, *cameras]),
        "",
        "[clock]",
        f"topic = {_q(choice.clock.topic.topic)}  # GUESS: {choice.clock_why}",
        f"# rate_hz = {fps}  # or frames at a fixed rate (instead of topic)",
        "",
        f"[state]  # GUESS ({_describe(state)}): {choice.state_why}",
        *_part_lines("state", choice.states, choice, action=False),
    ]
    used = {c.topic.topic for c in (*choice.actions, *choice.states)}
    others = [c for c in cands if c.topic.topic not in used and not _is_camera(c)]
    for other in [c for c in others if usable(c)][:5]:
        out.append(f"# other candidate: {_describe(other)}")
    out += ["", f"[action]  # GUESS ({_describe(action)}): {choice.action_why}"]
    if discrete:
        out += [f"topic = {_q(action.topic.topic)}", 'field = "data"']
        out += _list_lines("names", action.labels)
        if action.topic.topic != choice.clock.topic.topic:
            out.append(f"max_age = {_max_age(action)}  # seconds")
    else:
        out += _part_lines("action", choice.actions, choice, action=True)
    for cam in cameras:
        name = "".join(ch if ch.isalnum() else "_" for ch in cam.topic.topic.strip("/")) or "cam"
        out += ["", f"[cameras.{name}]  # GUESS ({_describe(cam)})"]
        out += [f"topic = {_q(cam.topic.topic)}", f"max_age = {_max_age(cam)}"]
    return "\n".join(out) + "\n"

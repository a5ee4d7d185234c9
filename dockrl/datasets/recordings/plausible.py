"""Warnings for an ingest whose result is implausible (the map is valid, the data is not).

A topic map can be valid and still make a useless dataset, silently: a
1-message clock topic gives one frame per file, a state topic mapped as the
action gives an action that is the state. Ingest runs these checks and puts
each finding, as one line, in the file's report entry (``checks``, also in
``warnings``) and ``dockrl ingest`` prints a ``warning:`` line for it:

- **few frames** (:func:`frame_warnings`): with a clock topic (a ``rate_hz``
  clock resamples on purpose), far fewer frames than the state topic has
  messages (under 1 in :data:`FEW_FRAMES_RATIO`, with at least
  :data:`FEW_FRAMES_MIN` state messages), naming the clock and its count;
- **constant action** (:class:`ActionWatch`): an action identical in every
  frame of an episode of at least :data:`CONSTANT_MIN_FRAMES` frames;
- **same fields** (:func:`map_warnings`, once per ingest, top-level
  ``warnings`` of the report): state and action components read from the
  same topic and field.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np

from dockrl.datasets.recordings.sync import EpisodeEnd, SyncedFrame, SyncStats
from dockrl.datasets.recordings.topic_map import TopicMap, VectorPart

#: "far fewer frames": fewer than one frame per this many state messages ...
FEW_FRAMES_RATIO = 10
#: ... when the state topic has at least this many messages.
FEW_FRAMES_MIN = 50
#: An episode shorter than this is not checked for a constant action.
CONSTANT_MIN_FRAMES = 10


def _fields(part: VectorPart) -> list[tuple[str, str]]:
    """(topic, field[name]) of each component a part reads."""
    if part.fields is not None:
        return [(part.topic, f) for f in part.fields]
    field = part.field or "data"
    if part.by_name is not None:
        return [(part.topic, f"{field}[{n}]") for n in (part.lookup or part.names)]
    if len(part.names) == 1:
        return [(part.topic, field)]
    return [(part.topic, f"{field}.{i}") for i in range(len(part.names))]


def map_warnings(tmap: TopicMap) -> list[str]:
    """The map-level finding: state and action read from the same fields."""
    if not tmap.action.vector:
        return []
    state = {x for p in tmap.state.parts for x in _fields(p)}
    same = [x for p in tmap.action.parts for x in _fields(p) if x in state]
    if not same:
        return []
    shown = ", ".join(f"{t} {f}" for t, f in same[:4]) + (" ..." if len(same) > 4 else "")
    return [
        f"{tmap.source}: state and action read the same fields ({shown}): the action "
        "repeats the state (map the command topic as the action)"
    ]


def frame_warnings(rec: Any, tmap: TopicMap, stats: SyncStats) -> list[str]:
    """The few-frames finding of one file (``rec``: its open recording)."""
    state, clock_topic = tmap.state.topic, tmap.clock_topic
    count = rec.channels[state].message_count if state in rec.channels else None
    if clock_topic is None or not count or count < FEW_FRAMES_MIN:
        return []  # a rate_hz clock resamples on purpose
    if stats.frames * FEW_FRAMES_RATIO >= count:
        return []
    n = rec.channels[clock_topic].message_count or 0
    clock = f"the clock topic {clock_topic} has {n:,} message{'s' * (n != 1)}"
    frames = f"{stats.frames:,} frame{'s' * (stats.frames != 1)}"
    return [f"{frames} from {count:,} messages of {state}: {clock}"]


class ActionWatch:
    """Passes sync events through and notes episodes whose action never changes."""

    def __init__(self, tmap: TopicMap) -> None:
        self.names = tmap.action.names
        self.vector = tmap.action.vector
        self.found: list[str] = []
        self._first: np.ndarray | None = None
        self._constant = True
        self._frames = 0

    def watch(self, events: Iterable[SyncedFrame | EpisodeEnd]) -> Iterator[Any]:
        """``events`` unchanged."""
        for event in events:
            if isinstance(event, EpisodeEnd):
                self._end(event.episode)
            else:
                self._frame(event.action)
            yield event

    def _frame(self, action: np.ndarray) -> None:
        self._frames += 1
        if self._first is None:
            self._first = np.array(action, copy=True)
        elif self._constant and not np.array_equal(action, self._first, equal_nan=True):
            self._constant = False

    def _end(self, episode: int) -> None:
        if self._constant and self._first is not None and self._frames >= CONSTANT_MIN_FRAMES:
            flat = self._first.ravel()
            value = (
                ", ".join(f"{n}={v:g}" for n, v in zip(self.names, flat, strict=False))
                if self.vector
                else repr(self.names[int(flat[0])])
            )
            self.found.append(
                f"episode {episode}: the action is constant over all {self._frames} frames "
                f"({value}): is the action topic a command?"
            )
        self._first, self._constant, self._frames = None, True, 0


def implausible(report: dict[str, Any]) -> list[str]:
    """Every finding of an ingest report, one line each (the map's, then per file
    ``path: finding``): what ``dockrl ingest`` prints as ``warning:`` lines."""
    lines = list(report.get("warnings", []))
    for entry in report.get("files", []):
        lines += [f"{entry['path']}: {check}" for check in entry.get("checks", [])]
    return lines

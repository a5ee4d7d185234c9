"""As-of topic joining: a streaming merge of one recording's messages into frames.

:func:`sync_frames` consumes the messages of one recording in reading order
(log-time order; file order for ``split = "clock_reset"``, where a log time
that goes back starts a new episode; otherwise log times must not decrease)
and yields :class:`SyncedFrame` and
:class:`EpisodeEnd` events. It holds only the latest message of every
joined topic and one pending frame, so memory does not grow with the
recording's length. The rules (``docs/topic-map.md``):

* frame times are the clock topic's messages, or ``start + k / rate_hz``;
* every other topic joins as of the frame time: its latest message with
  ``log_time <= t`` (never a later one), no older than its ``max_age``;
  otherwise the frame is dropped and counted (``missing:<topic>``,
  ``stale:<topic>``, ``no_episode``);
* ``next.reward[t]`` sums the reward messages in ``(t, t_next_kept]``;
* success is the latest success message at the episode's end.

>>> percentile_ns([10, 20, 30, 40], 50)
25.0
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.datasets.recordings.messages import get_field
from dockrl.datasets.recordings.model import SourceMessage
from dockrl.datasets.recordings.topic_map import NS, TopicMap, VectorPart
from dockrl.errors import SourceError, SyncError, TopicMapError

F32_MAX = float(np.finfo(np.float32).max)
#: Fraction of dropped frames above which the report warns.
DROP_WARNING = 0.2


@dataclass
class SyncedFrame:
    """One frame: state, action, the camera messages (undecoded) and next.* values."""

    episode: int
    time_ns: int
    state: NDArray[np.float32]
    action: NDArray[Any]
    images: dict[str, SourceMessage]
    task: str
    reward: float = 0.0
    done: bool = False
    success: bool = False


@dataclass(frozen=True)
class EpisodeEnd:
    """The end of an episode of a file (``episode`` counts from 0 within the file)."""

    episode: int
    frames: int
    success: bool | None
    task: str


@dataclass
class SyncStats:
    """Counts of one file's sync, for the ingest report."""

    episodes: int = 0
    frames: int = 0
    empty_episodes: int = 0
    dropped: Counter[str] = field(default_factory=Counter)
    ages_ns: dict[str, list[int]] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary: ages as p50/p95 in seconds."""
        return {
            "episodes": self.episodes,
            "frames": self.frames,
            "empty_episodes": self.empty_episodes,
            "dropped": dict(sorted(self.dropped.items())),
            "sync_age_s": {
                topic: {
                    "p50": percentile_ns(ages, 50) / NS,
                    "p95": percentile_ns(ages, 95) / NS,
                }
                for topic, ages in sorted(self.ages_ns.items())
                if ages
            },
            "warnings": list(self.warnings),
        }


def percentile_ns(values: list[int], q: float) -> float:
    """Linear-interpolated percentile of integer nanoseconds (numpy's default)."""
    return float(np.percentile(np.asarray(values, dtype=np.float64), q))


def _truthy(value: Any) -> bool:
    if isinstance(value, str):
        return value.strip().lower() in ("1", "true", "yes", "docked", "success")
    return bool(value)


class _Sync:
    """The state machine behind :func:`sync_frames` (one file)."""

    def __init__(self, tmap: TopicMap, path: str, stats: SyncStats) -> None:
        self.tm = tmap
        self.path = path
        self.stats = stats
        self.latest: dict[str, SourceMessage] = {}
        # (topic, max age) of the topics a frame joins as of its time; a part on
        # the clock topic takes the clock message itself.
        req: list[tuple[str, int]] = []
        for part in (*tmap.state.parts, *tmap.action.parts):
            if part.topic != tmap.clock_topic and (part.topic, part.max_age_ns) not in req:
                req.append((part.topic, part.max_age_ns))
        req.extend((c.topic, c.max_age_ns) for c in tmap.cameras)
        self.required = req
        self.multi = tmap.split in ("marker", "clock_reset")
        # (a marker topic without messages has its own error: no episode marker)
        self.frame_topics = tmap.frame_topics() - {tmap.marker_topic}
        self.seen: set[str] = set()
        for topic, _ in req:
            stats.ages_ns.setdefault(topic, [])
        self.episode = -1 if tmap.split == "marker" else 0
        self.episode_open = tmap.split != "marker"
        self.episode_start: int | None = None
        self.episode_frames = 0
        self.task: str | None = None
        self.pending: SyncedFrame | None = None
        self.candidates: list[tuple[int, SourceMessage | None]] = []
        self.next_tick: int | None = None
        self.tick_k = 0
        self.last_time: int | None = None
        self.reward_lost = 0

    # -- values ------------------------------------------------------------
    def _value(self, msg: SourceMessage, path: str) -> Any:
        try:
            return get_field(msg.decode(), path)
        except LookupError as err:
            text = f"{self.path}: topic {msg.topic}: field {path}: not in the message"
            raise TopicMapError(text) from err

    def _number(self, msg: SourceMessage, path: str) -> float:
        value = self._value(msg, path)
        if type(value) is float:  # the common case, checked first
            return value
        if isinstance(value, str) or not isinstance(value, (int, float, np.number, bool)):
            text = f"{self.path}: topic {msg.topic}: field {path}: expected a number, got {value!r}"
            raise SourceError(text)
        return float(value)

    def _vector(self, msg: SourceMessage, path: str, n: int) -> NDArray[np.float64]:
        value = self._value(msg, path)
        if n == 1 and isinstance(value, (int, float, np.number, bool)):
            return np.array([float(value)], dtype=np.float64)  # a scalar field
        try:
            arr = np.asarray(list(value), dtype=np.float64)
        except (TypeError, ValueError) as err:
            text = f"{self.path}: topic {msg.topic}: field {path}: expected numbers, got {value!r}"
            raise SourceError(text) from err
        if arr.shape != (n,):
            text = (
                f"{self.path}: topic {msg.topic}: field {path}: expected {n} values, got {arr.size}"
            )
            raise SourceError(text)
        return arr

    def _by_name(self, msg: SourceMessage, part: VectorPart) -> NDArray[np.float64]:
        assert part.field is not None and part.by_name is not None  # parse_topic_map
        labels = self._value(msg, part.by_name)
        where = f"{self.path}: topic {msg.topic}"
        try:
            index = {str(name): i for i, name in enumerate(labels)}
        except TypeError as err:
            text = f"{where}: field {part.by_name}: expected a list of names, got {labels!r}"
            raise SourceError(text) from err
        values = self._vector(msg, part.field, len(index))
        out = np.empty(len(part.names), dtype=np.float64)
        for k, name in enumerate(part.lookup or part.names):
            i = index.get(name)
            if i is None:
                text = (
                    f"{where}: field {part.by_name}: name {name!r} not in the message at "
                    f"log_time {msg.log_time} (names: {sorted(index)})"
                )
                raise TopicMapError(text)
            out[k] = values[i]
        return out

    def _part(self, msg: SourceMessage, part: VectorPart) -> NDArray[np.float64]:
        if part.fields is not None:
            return np.array([self._number(msg, f) for f in part.fields], dtype=np.float64)
        if part.by_name is not None:
            return self._by_name(msg, part)
        return self._vector(msg, part.field or "data", len(part.names))

    def _message(self, part: VectorPart, clock_msg: SourceMessage | None) -> SourceMessage:
        if clock_msg is not None and part.topic == self.tm.clock_topic:
            return clock_msg
        return self.latest[part.topic]

    def _joined(
        self, parts: tuple[VectorPart, ...], clock_msg: SourceMessage | None
    ) -> tuple[NDArray[np.float64], SourceMessage]:
        if len(parts) == 1:
            msg = self._message(parts[0], clock_msg)
            return self._part(msg, parts[0]), msg
        msgs = [self._message(p, clock_msg) for p in parts]
        values = [self._part(m, p) for m, p in zip(msgs, parts, strict=True)]
        return np.concatenate(values), msgs[0]

    def _state(self, clock_msg: SourceMessage | None) -> NDArray[np.float32]:
        st = self.tm.state
        arr, msg = self._joined(st.parts, clock_msg)
        if arr.size <= 8 and all(math.isfinite(v) for v in arr.tolist()):
            return self._cast(arr, st.dtype, st.names, msg, "state")
        bad = np.isinf(arr) if st.allow_nan else ~np.isfinite(arr)
        if bad.any():
            name = st.names[int(np.flatnonzero(bad)[0])]
            text = (
                f"{self.path}: topic {msg.topic}: field {name}: {arr[bad][0]} in the state at "
                f"log_time {msg.log_time} (set [state] allow_nan = true for absent values)"
            )
            raise SourceError(text)
        return self._cast(arr, st.dtype, st.names, msg, "state")

    def _cast(
        self,
        arr: NDArray[np.float64],
        dtype: str,
        names: tuple[str, ...],
        msg: SourceMessage,
        key: str,
    ) -> NDArray[Any]:
        if dtype == "float64":
            return arr
        if arr.size <= 8 and all(-F32_MAX <= v <= F32_MAX or v != v for v in arr.tolist()):
            return arr.astype(np.float32)  # small and in range (NaN passes): no array checks
        with np.errstate(over="ignore"):
            out = arr.astype(np.float32)
        over = np.isinf(out) & np.isfinite(arr)
        if over.any():
            i = int(np.flatnonzero(over)[0])
            text = (
                f"{self.path}: topic {msg.topic}: field {names[i]}: {arr[i]} at log_time "
                f'{msg.log_time} does not fit float32 (set [{key}] dtype = "float64")'
            )
            raise SourceError(text)
        return out

    def _action(self, clock_msg: SourceMessage | None) -> NDArray[Any]:
        am = self.tm.action
        if am.vector:
            arr, msg = self._joined(am.parts, clock_msg)
            if arr.size <= 8 and all(math.isfinite(v) for v in arr.tolist()):
                return self._cast(arr, am.dtype, am.names, msg, "action")
            bad = np.isinf(arr) if am.allow_nan else ~np.isfinite(arr)
            if bad.any():
                name = am.names[int(np.flatnonzero(bad)[0])]
                text = (
                    f"{self.path}: topic {msg.topic}: field {name}: non-finite action {arr} at "
                    f"log_time {msg.log_time} (set [action] allow_nan = true for absent values)"
                )
                raise SourceError(text)
            return self._cast(arr, am.dtype, am.names, msg, "action")
        msg = self._message(am.parts[0], clock_msg)
        value = self._value(msg, am.field)
        if isinstance(value, str):
            if value not in am.names:
                text = (
                    f"{self.path}: topic {msg.topic}: field {am.field}: unknown action label "
                    f"{value!r} (names: {list(am.names)})"
                )
                raise SourceError(text)
            return np.array([am.names.index(value)], dtype=np.int64)
        if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
            if not 0 <= int(value) < len(am.names):
                text = (
                    f"{self.path}: topic {msg.topic}: field {am.field}: action index {value} "
                    f"out of range 0..{len(am.names) - 1}"
                )
                raise SourceError(text)
            return np.array([int(value)], dtype=np.int64)
        where = f"{self.path}: topic {msg.topic}: field {am.field}"
        text = f"{where}: expected a label or index, got {value!r}"
        raise SourceError(text)

    def _task(self, t: int) -> str:
        if self.tm.task is not None:
            return self.tm.task
        src = self.tm.task_source
        assert src is not None  # parse_topic_map sets one of task / task_source
        msg = self.latest.get(src.topic)
        if msg is None:
            text = f"{self.path}: topic {src.topic}: no task message at or before log_time {t}"
            raise SyncError(text)
        value = self._value(msg, src.field)
        if not isinstance(value, str) or not value:
            where = f"{self.path}: topic {src.topic}: field {src.field}"
            text = f"{where}: expected a task string, got {value!r}"
            raise SourceError(text)
        return value

    # -- frames -------------------------------------------------------------
    def _resolve(self, t: int, clock_msg: SourceMessage | None) -> Iterator[SyncedFrame]:
        if not self.episode_open:
            self.stats.dropped["no_episode"] += 1
            return
        for topic, max_age in self.required:
            msg = self.latest.get(topic)
            if msg is None:
                self.stats.dropped[f"missing:{topic}"] += 1
                return
            if t - msg.log_time > max_age:
                self.stats.dropped[f"stale:{topic}"] += 1
                return
        for topic, _ in self.required:
            self.stats.ages_ns[topic].append(t - self.latest[topic].log_time)
        state = self._state(clock_msg)
        action = self._action(clock_msg)
        if self.task is None:
            self.task = self._task(t)
        images = {c.name: self.latest[c.topic] for c in self.tm.cameras}
        frame = SyncedFrame(self.episode, t, state, action, images, self.task)
        self.episode_frames += 1
        if self.pending is not None:
            yield self.pending
        self.pending = frame

    def _resolve_before(self, t: int, inclusive: bool) -> Iterator[SyncedFrame]:
        """Resolve the frame times before ``t`` (or at ``t`` when inclusive)."""
        if self.tm.rate_hz is not None:
            while self.next_tick is not None and (
                self.next_tick < t or (inclusive and self.next_tick == t)
            ):
                yield from self._resolve(self.next_tick, None)
                self.tick_k += 1
                assert self.episode_start is not None
                self.next_tick = self.episode_start + round(self.tick_k * NS / self.tm.rate_hz)
            return
        keep: list[tuple[int, SourceMessage | None]] = []
        for ct, cmsg in self.candidates:
            if ct < t or (inclusive and ct == t):
                yield from self._resolve(ct, cmsg)
            else:
                keep.append((ct, cmsg))
        self.candidates = keep

    def _start_episode(self, t: int) -> None:
        self.episode += 1
        self.episode_open = True
        self.episode_start = t
        self.episode_frames = 0
        self.task = None
        if self.tm.success is not None:
            self.latest.pop(self.tm.success.topic, None)
        if self.tm.rate_hz is not None:
            self.tick_k = 0
            self.next_tick = t

    def _end_episode(self) -> Iterator[SyncedFrame | EpisodeEnd]:
        if not self.episode_open:
            return
        if self.pending is None and self.multi:
            self.stats.empty_episodes += 1  # e.g. a run before the command topic existed
            self.episode_open = False
            return
        if self.pending is None:
            text = (
                f"{self.path}: episode {self.episode} (from log_time {self.episode_start}): "
                f"empty episode, no frame left (dropped: {dict(self.stats.dropped) or 'none'})"
            )
            raise SyncError(text)
        success: bool | None = None
        if self.tm.success is not None:
            smsg = self.latest.get(self.tm.success.topic)
            success = smsg is not None and _truthy(self._value(smsg, self.tm.success.field))
        last = self.pending
        last.done = True
        last.success = bool(success)
        if self.tm.reward is None:
            last.reward = 1.0 if success else 0.0
        self.pending = None
        yield last
        self.stats.episodes += 1
        self.stats.frames += self.episode_frames
        yield EpisodeEnd(self.episode, self.episode_frames, success, last.task)
        self.episode_open = False

    def feed(self, msg: SourceMessage) -> Iterator[SyncedFrame | EpisodeEnd]:
        t = msg.log_time
        if self.last_time is not None and t < self.last_time:
            if self.tm.split != "clock_reset":
                text = (
                    f"{self.path}: topic {msg.topic}: log_time {t} is before the previous "
                    f"message's {self.last_time} (log times must not decrease; for a log whose "
                    'runs each restart the clock set [episodes] split = "clock_reset")'
                )
                raise SyncError(text)
            # the clock went back: the run so far is an episode, a new one starts at t
            yield from self._resolve_before(self.last_time, inclusive=True)
            yield from self._end_episode()
            self.latest.clear()
            self.candidates = []
            self._start_episode(t)
        if self.last_time is None and self.tm.split != "marker":
            self.episode_start = t
            if self.tm.rate_hz is not None:
                self.next_tick = t
        self.last_time = t
        yield from self._resolve_before(t, inclusive=False)
        topic = msg.topic
        self.seen.add(topic)
        if topic == self.tm.marker_topic:
            yield from self._end_episode()
            self._start_episode(t)
        if self.tm.reward is not None and topic == self.tm.reward.topic:
            value = self._number(msg, self.tm.reward.field)
            if self.pending is not None and self.episode_open:
                self.pending.reward += value
            else:
                self.reward_lost += 1
        if topic == self.tm.clock_topic:
            self.candidates.append((t, msg))
        self.latest[topic] = msg

    def finish(self) -> Iterator[SyncedFrame | EpisodeEnd]:
        if self.last_time is None:
            text = f"{self.path}: no message on the mapped topics"
            raise SyncError(text)
        for topic in sorted(self.frame_topics - self.seen):
            text = f"{self.path}: topic {topic}: mapped in the topic map but has no messages"
            raise TopicMapError(text)
        yield from self._resolve_before(self.last_time, inclusive=True)
        if self.tm.split == "marker" and self.episode < 0:
            text = f"{self.path}: topic {self.tm.marker_topic}: no episode marker in the recording"
            raise SyncError(text)
        yield from self._end_episode()
        if self.stats.frames == 0:
            text = (
                f"{self.path}: no frame in the file ({self.stats.empty_episodes} empty "
                f"episode(s); dropped: {dict(self.stats.dropped) or 'none'})"
            )
            raise SyncError(text)
        if self.reward_lost:
            self.stats.warnings.append(
                f"{self.reward_lost} reward message(s) before an episode's first frame ignored"
            )
        dropped = sum(self.stats.dropped.values())
        if dropped > DROP_WARNING * (dropped + self.stats.frames):
            worst, count = self.stats.dropped.most_common(1)[0]
            self.stats.warnings.append(
                f"{dropped} of {dropped + self.stats.frames} frames dropped "
                f"(most: {worst} x{count}); check the max_age values"
            )


def sync_frames(
    messages: Iterable[SourceMessage], tmap: TopicMap, path: str, stats: SyncStats | None = None
) -> Iterator[SyncedFrame | EpisodeEnd]:
    """Join one file's messages (file order) into frames and episode ends.

    ``stats`` (if given) is filled as the iterator advances: episodes,
    frames, dropped frames by reason, per-topic sync ages and warnings.
    """
    sync = _Sync(tmap, path, stats if stats is not None else SyncStats())
    for msg in messages:
        yield from sync.feed(msg)
    yield from sync.finish()


__all__ = ["EpisodeEnd", "SyncStats", "SyncedFrame", "percentile_ns", "sync_frames"]

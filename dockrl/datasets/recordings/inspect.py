"""What a recording holds: per topic its type, encoding, count, rate and time span.

:func:`summarize` reads one recording once, without decoding a message (a
compressed rosbag2 bag's payloads are decompressed, and its compression named; of a
ROS 2 ``cdr`` topic it also reads the first message's 2-byte CDR header: a
big-endian one is rare, and a writer bug when the payload is little-endian;
see the topic map's ``cdr_little_endian``);
:func:`inspect_json` merges several summaries into the one JSON object
``dockrl inspect --json`` prints (topics merged by name, counts summed).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dockrl.datasets.recordings.open import open_recording
from dockrl.datasets.recordings.ros2_schemas import cdr_kind

NS = 1_000_000_000


@dataclass
class TopicSummary:
    """One topic of one recording (times in ns; None without messages)."""

    topic: str
    type: str
    encoding: str
    count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None
    #: a ``cdr`` topic's first message's representation id (``CDR_LE``, ``CDR_BE``, ...)
    cdr_header: str | None = None

    @property
    def big_endian(self) -> bool:
        """True when the first message's CDR header says big-endian."""
        return self.cdr_header is not None and self.cdr_header.endswith("_BE")

    @property
    def span_s(self) -> float:
        """Seconds from the first to the last message."""
        if self.first_ns is None or self.last_ns is None:
            return 0.0
        return (self.last_ns - self.first_ns) / NS

    @property
    def rate_hz(self) -> float | None:
        """Mean rate: (count - 1) / span; None with fewer than two messages or no span."""
        span = self.span_s
        return (self.count - 1) / span if self.count > 1 and span > 0 else None

    def to_dict(self) -> dict[str, Any]:
        """JSON-able (times as ns, rate in Hz)."""
        return {
            "topic": self.topic,
            "type": self.type,
            "encoding": self.encoding,
            "count": self.count,
            "rate_hz": self.rate_hz,
            "first_ns": self.first_ns,
            "last_ns": self.last_ns,
            "cdr_header": self.cdr_header,
        }


@dataclass
class RecordingSummary:
    """One recording: its format, compression (rosbag2's ``zstd (message)`` /
    ``zstd (file)``, else None) and topics."""

    path: Path
    format: str
    topics: list[TopicSummary]
    compression: str | None = None
    #: what the reader worked around (a ROS 1 bag's damaged index), one line each
    notes: list[str] = field(default_factory=list)

    @property
    def messages(self) -> int:
        """Messages over all topics."""
        return sum(t.count for t in self.topics)

    @property
    def start_ns(self) -> int | None:
        """The first message's log time."""
        firsts = [t.first_ns for t in self.topics if t.first_ns is not None]
        return min(firsts) if firsts else None

    @property
    def end_ns(self) -> int | None:
        """The last message's log time."""
        lasts = [t.last_ns for t in self.topics if t.last_ns is not None]
        return max(lasts) if lasts else None

    @property
    def duration_s(self) -> float:
        """Seconds from the first to the last message."""
        start, end = self.start_ns, self.end_ns
        return 0.0 if start is None or end is None else (end - start) / NS

    def to_dict(self) -> dict[str, Any]:
        """JSON-able."""
        return {
            "path": str(self.path),
            "format": self.format,
            "compression": self.compression,
            "notes": list(self.notes),
            "duration_s": self.duration_s,
            "messages": self.messages,
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
            "topics": [t.to_dict() for t in self.topics],
        }


def summarize(path: str | Path, *, ros_distro: str | None = None) -> RecordingSummary:
    """Read ``path`` once (no decoding) and count every topic's messages and times."""
    path = Path(path)
    with open_recording(path, ros_distro=ros_distro) as rec:
        topics = {
            name: TopicSummary(name, info.schema_name, info.message_encoding)
            for name, info in sorted(rec.channels.items())
        }
        cdr = {name for name, info in rec.channels.items() if info.message_encoding == "cdr"}
        for msg in rec.iter_messages(list(topics)):
            t = topics[msg.topic]
            if t.count == 0 and msg.topic in cdr:
                t.cdr_header = cdr_header(msg.data)
            t.count += 1
            if t.first_ns is None or msg.log_time < t.first_ns:
                t.first_ns = msg.log_time
            if t.last_ns is None or msg.log_time > t.last_ns:
                t.last_ns = msg.log_time
        compression = getattr(rec, "compression", None)
        notes = list(getattr(rec, "reader_warnings", []))
        return RecordingSummary(path, rec.format, list(topics.values()), compression, notes)


def cdr_header(data: bytes) -> str:
    """The name of the CDR representation id ``data`` starts with (hex when unknown).

    >>> cdr_header(bytes.fromhex("00000000")), cdr_header(bytes.fromhex("1234")), cdr_header(b"")
    ('CDR_BE', '0x1234', 'none')
    """
    if len(data) < 2:
        return "none"
    return cdr_kind(data) or f"0x{int.from_bytes(data[:2], 'big'):04x}"


def inspect_json(summaries: Sequence[RecordingSummary]) -> dict[str, Any]:
    """``{"inputs": [...], "messages": N, "topics": [...]}``, topics merged by name.

    A merged topic's ``rate_hz`` is its messages over its time on every input
    (sum of ``count - 1`` over the sum of spans); its type is the inputs' one
    type, or the distinct types joined with ``|`` (so are the encodings and
    the ``cdr`` topics' first CDR headers, ``cdr_header``; None for others).
    """
    merged: dict[str, dict[str, Any]] = {}
    for summary in summaries:
        for t in summary.topics:
            entry = merged.setdefault(
                t.topic,
                {
                    "topic": t.topic,
                    "types": [],
                    "encodings": [],
                    "headers": [],
                    "count": 0,
                    "n": 0,
                    "span": 0.0,
                },
            )
            pairs = (("types", t.type), ("encodings", t.encoding), ("headers", t.cdr_header))
            for key, value in pairs:
                if value is not None and value not in entry[key]:
                    entry[key].append(value)
            entry["count"] += t.count
            if t.rate_hz is not None:
                entry["n"] += t.count - 1
                entry["span"] += t.span_s
    topics = [
        {
            "topic": e["topic"],
            "type": "|".join(e["types"]),
            "encoding": "|".join(e["encodings"]),
            "count": e["count"],
            "rate_hz": e["n"] / e["span"] if e["span"] > 0 else None,
            "cdr_header": "|".join(e["headers"]) or None,
        }
        for e in sorted(merged.values(), key=lambda e: e["topic"])
    ]
    return {
        "inputs": [s.to_dict() for s in summaries],
        "messages": sum(s.messages for s in summaries),
        "topics": topics,
    }


def format_summary(summary: RecordingSummary) -> str:
    """The text ``dockrl inspect`` prints for one recording (a topic whose CDR header says
    big-endian has ``(big-endian)`` after its encoding, and a note below the table)."""
    packed = f", {summary.compression} compression" if summary.compression else ""
    head = (
        f"{summary.path}  ({summary.format}{packed}, {summary.duration_s:.2f} s, "
        f"{summary.messages} messages)"
    )
    rows = [("topic", "type", "encoding", "count", "rate_hz", "first_s", "last_s")]
    start = summary.start_ns or 0
    for t in summary.topics:
        rate = "-" if t.rate_hz is None else f"{t.rate_hz:.2f}"
        first = "-" if t.first_ns is None else f"{(t.first_ns - start) / NS:.3f}"
        last = "-" if t.last_ns is None else f"{(t.last_ns - start) / NS:.3f}"
        encoding = f"{t.encoding} ({t.cdr_header}, big-endian)" if t.big_endian else t.encoding
        rows.append((t.topic, t.type, encoding, str(t.count), rate, first, last))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [head]
    for r in rows:
        cells = [
            c.ljust(w) if i < 3 else c.rjust(w)
            for i, (c, w) in enumerate(zip(r, widths, strict=True))
        ]
        lines.append("  " + "  ".join(cells).rstrip())
    lines += [f"  note: {note}" for note in summary.notes]
    big = [t.topic for t in summary.topics if t.big_endian]
    if big:
        lines.append(
            f"  note: {', '.join(big)}: the CDR header says big-endian (rare in ROS 2); if the "
            "decoded values look wrong, list it in the topic map's cdr_little_endian"
        )
    return "\n".join(lines)

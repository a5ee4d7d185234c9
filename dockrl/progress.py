"""The one progress protocol of dockrl.

Every long-running function (the stages, merge, the hub's hashing and
verification, training, evaluation, the refine loop, the runner, sweeps and
the paper's experiments) takes ``progress: Progress | None`` and calls it with
a :class:`ProgressEvent` as its work advances. A caller that wants a bar, a
log line or a counter writes one function of one argument and passes it to any
of them; the CLI renders them all with one adapter
(``dockrl.commands.progress_display``).

An event says who reports (``stage``), what is counted (``unit``), how many
are done and how many there will be (``done``/``total``; ``total`` is None when
it is not known ahead), a human line (``message``) and, where there is one,
the thing just finished (``item``: an :class:`~dockrl.evaluation.rollouts.EpisodeRecord`,
a tele-operated episode, a file path). Within one ``(stage, unit)`` ``done``
never decreases, and a counted piece of work that finishes normally ends with
``done == total``. An event with ``unit == ""`` carries only a message (a step
of a loop: "arm gaussian: training (iteration 2)").

Progress callbacks run in the caller's process (worker processes report
through their executor's ``on_result``), so they may touch a terminal; they
must not raise.

>>> seen = []
>>> emit(seen.append, "discretize", unit="episodes", done=1, total=2)
>>> emit(None, "discretize", unit="episodes", done=2, total=2)  # no callback: nothing
>>> seen[0].fraction, seen[0].counted
(0.5, True)
>>> say(seen.append, "refine", "gaussian: training (iteration 1)")
>>> seen[1].message, seen[1].counted
('gaussian: training (iteration 1)', False)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["Progress", "ProgressEvent", "Tally", "emit", "prefixed", "say"]


@dataclass(frozen=True, slots=True)
class ProgressEvent:
    """One step of a long piece of work (see the module docstring for the rules)."""

    stage: str
    """Who reports: a stage name (``ingest``, ``discretize``, ``evaluate``, ...),
    ``hub``, ``refine``, a pipeline stage's name in ``dockrl run``, ..."""
    unit: str = ""
    """What ``done`` and ``total`` count: ``files``, ``episodes``, ``trials``,
    ``revisions``, ``cells``; ``""`` for a message-only event."""
    done: int = 0
    """How many units are finished."""
    total: int | None = None
    """How many units there will be; None when not known ahead."""
    message: str = ""
    """One human line about what was just done or is being done ("" for none)."""
    item: Any = None
    """The thing just finished, when there is one (an episode record, a path)."""

    @property
    def counted(self) -> bool:
        """True for an event that counts units (has a ``unit``)."""
        return bool(self.unit)

    @property
    def fraction(self) -> float | None:
        """``done / total`` in [0, 1], or None when the total is unknown or zero."""
        if not self.total:
            return None
        return min(1.0, max(0.0, self.done / self.total))


#: What every long-running dockrl function accepts as ``progress=``.
Progress = Callable[[ProgressEvent], None]


def emit(
    progress: Progress | None,
    stage: str,
    *,
    unit: str = "",
    done: int = 0,
    total: int | None = None,
    message: str = "",
    item: Any = None,
) -> None:
    """Send one event to ``progress`` (nothing when it is None)."""
    if progress is not None:
        progress(ProgressEvent(stage, unit, done, total, message, item))


def say(progress: Progress | None, stage: str, message: str) -> None:
    """Send a message-only event (a step of a loop) to ``progress``."""
    emit(progress, stage, message=message)


def prefixed(progress: Progress | None, stage: str) -> Progress | None:
    """``progress`` with every event re-labelled as coming from ``stage``.

    The runner passes its stages a callback like this, so ``dockrl run``
    shows ``discretize-raw`` rather than ``discretize`` for the pipeline
    stage of that name. Messages keep their text; counted events keep
    their unit.

    >>> seen = []
    >>> p = prefixed(seen.append, "raw")
    >>> emit(p, "ingest", unit="files", done=1, total=3)
    >>> seen[0].stage, seen[0].unit, seen[0].done
    ('raw', 'files', 1)
    >>> prefixed(None, "raw") is None
    True
    """
    if progress is None:
        return None
    outer = progress

    def relabel(event: ProgressEvent) -> None:
        outer(ProgressEvent(stage, event.unit, event.done, event.total, event.message, event.item))

    return relabel


class Tally:
    """Counts finished units of one ``(stage, unit)`` and reports each.

    >>> seen = []
    >>> t = Tally(seen.append, "merge", "episodes", total=2)
    >>> t.advance(message="episode 0")
    >>> t.advance(2 - t.done)
    >>> [(e.done, e.total, e.message) for e in seen]
    [(0, 2, ''), (1, 2, 'episode 0'), (2, 2, '')]
    """

    def __init__(self, progress: Progress | None, stage: str, unit: str, total: int | None) -> None:
        self.progress = progress
        self.stage = stage
        self.unit = unit
        self.total = total
        self.done = 0
        emit(progress, stage, unit=unit, done=0, total=total)

    def advance(self, n: int = 1, *, message: str = "", item: Any = None) -> None:
        """``n`` more units are done; report the new count."""
        self.done += n
        emit(
            self.progress,
            self.stage,
            unit=self.unit,
            done=self.done,
            total=self.total,
            message=message,
            item=item,
        )

"""The CLI's one renderer of :mod:`dockrl.progress` events.

Every command that runs long work passes a :class:`ProgressDisplay` as the
library's ``progress=`` callback. On stderr it shows one bar per
``(stage, unit)`` whose total is known, a counter for those whose total is
not, and a status line with the latest message (a bar shows its latest
message until it is full, and full bars go when the next one starts); with ``log_messages`` each
message is also printed as a line that stays (the refine loop and sweeps,
whose steps are worth a log). Bars disappear when the work ends, so stdout
keeps only the command's result lines.
"""

from __future__ import annotations

from types import TracebackType

from rich.console import Console
from rich.progress import (
    BarColumn,
    Progress,
    SpinnerColumn,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
)

from dockrl.progress import ProgressEvent

__all__ = ["ProgressDisplay"]


class ProgressDisplay:
    """A :data:`dockrl.progress.Progress` callback that draws rich bars on stderr.

    Use it as a context manager around the library call::

        with ProgressDisplay() as progress:
            discretize_dataset(src, out, spec, progress=progress)
    """

    def __init__(
        self,
        *,
        log_messages: bool = False,
        console: Console | None = None,
        transient: bool = True,
    ) -> None:
        self.console = console or Console(stderr=True)
        self.log_messages = log_messages
        self.transient = transient
        self.bars = Progress(
            SpinnerColumn(),
            TextColumn("{task.description}"),
            BarColumn(),
            TextColumn("{task.fields[count]}"),
            TimeElapsedColumn(),
            console=self.console,
            transient=transient,
        )
        self.tasks: dict[tuple[str, str], TaskID] = {}
        self.status: TaskID | None = None
        self.events = 0
        self.active = False  # the display starts with the first event (an early error
        # leaves stderr with its one line only)
        self.started = False

    def __enter__(self) -> ProgressDisplay:
        self.active = True
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.active = False
        if self.started:
            self.bars.stop()
            self.started = False

    def __call__(self, event: ProgressEvent) -> None:
        self.events += 1
        if self.active and not self.started:
            self.bars.start()
            self.started = True
        if event.counted:
            self._count(event)
        elif event.message:
            self._say(event)

    def _count(self, event: ProgressEvent) -> None:
        key = (event.stage, event.unit)
        label = f"{event.stage} {event.unit}"
        finished = event.total is not None and event.done >= event.total
        text = f"{label}: {event.message}" if event.message and not finished else label
        count = f"{event.done}/{event.total}" if event.total is not None else str(event.done)
        task = self.tasks.get(key)
        if task is None:
            self._drop_finished()
            task = self.tasks[key] = self.bars.add_task(text, total=event.total, count=count)
        self.bars.update(
            task, completed=event.done, total=event.total, description=text, count=count
        )

    def _drop_finished(self) -> None:
        """Remove full bars when a new one starts (a pipeline's bars do not pile up),
        unless the display keeps its bars (``transient=False``)."""
        if not self.transient:
            return
        finished = {t.id for t in self.bars.tasks if t.finished}
        for key, task in list(self.tasks.items()):
            if task in finished:
                self.bars.remove_task(task)
                del self.tasks[key]

    def _say(self, event: ProgressEvent) -> None:
        text = f"{event.stage}: {event.message}"
        if self.status is None:
            self.status = self.bars.add_task(text, total=None, count="")
        self.bars.update(self.status, description=text)
        if self.log_messages:
            self.bars.console.print(text, highlight=False, soft_wrap=True)  # whole lines

"""Executors: run independent work items on a local process pool or on Ray.

The one parallel-map abstraction of dockrl: ingest, evaluate (through
:func:`dockrl.evaluation.rollouts.evaluate_policy`), refine and sweeps take an
:class:`Executor` (or its name, see :func:`using_executor`).

Every executor returns results in the order of its inputs, so anything
built from them (episode order in a dataset, evaluation tables) is the same
whatever the executor and the worker count. Work functions must be
module-level (picklable) and must derive their randomness from their item
(e.g. a per-episode seed), never from the worker they land on.

- ``map(fn, items, *, on_result=None) -> list`` — all results, in input order;
  ``on_result(i, result)`` is called in the caller's process as each item
  finishes (completion order), for progress.
- ``imap(fn, items, *, window=None) -> Iterator`` — results one by one in input
  order with at most ``window`` items in flight (default ``2 * workers``), so
  memory holds a bounded number of results.
- executors are context managers: inside ``with`` a :class:`LocalExecutor`
  keeps its process pool across calls (a refine loop or a sweep pays the
  worker start-up once); ``close()`` ends it. Outside ``with`` each call uses
  a pool of its own. :class:`RayExecutor` disconnects from a Ray instance it
  started on ``close()``.

Local worker processes all start the same way (:func:`mp_context`:
``forkserver`` where the platform has it, else ``spawn``), so scripts that use
``workers >= 2`` need the ``if __name__ == "__main__"`` guard.

>>> ex = make_executor("local", workers=1)
>>> ex.map(abs, [-2, 3, -4])
[2, 3, 4]
>>> list(ex.imap(abs, [-5, 6]))
[5, 6]
"""

from __future__ import annotations

import collections
import contextlib
import functools
import multiprocessing as mp
import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol, TypeVar

from dockrl.errors import DockrlError, ExecutorError

T = TypeVar("T")
R = TypeVar("R")


def watch_parent(pid: int, every: float = 0.5) -> None:
    """A worker's initializer: exit as soon as process ``pid`` (the one that started
    the pool) is gone, so a ``kill -9`` of it leaves no worker writing on."""
    import threading
    import time

    def watch() -> None:
        while True:
            time.sleep(every)
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                os._exit(1)
            except PermissionError:
                continue  # alive (or its pid reused by another user's process)

    threading.Thread(target=watch, name="dockrl-watch-parent", daemon=True).start()


#: The start method of every local worker process dockrl starts.
START_METHOD = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"


def mp_context(preload: Sequence[str] = ()) -> Any:
    """The multiprocessing context of dockrl's worker processes (:data:`START_METHOD`).

    ``forkserver`` forks children from a clean single-threaded server, so no
    lock or thread of this process (PyAV, OpenCV, reader threads) is
    inherited; ``preload`` names modules the server imports once (only the
    first pool of a process starts the server, later lists are ignored).
    """
    ctx = mp.get_context(START_METHOD)
    if START_METHOD == "forkserver" and preload:
        ctx.set_forkserver_preload(list(preload))
    return ctx


class Executor(Protocol):
    """What the stages need: an ordered, parallel ``map`` / ``imap``."""

    @property
    def name(self) -> str: ...

    @property
    def workers(self) -> int: ...

    def map(
        self,
        fn: Callable[[T], R],
        items: Iterable[T],
        *,
        on_result: Callable[[int, R], None] | None = None,
    ) -> list[R]:
        """Apply ``fn`` to every item; results in input order.

        ``on_result(i, result)`` is called in the parent as each item
        finishes (in completion order), for progress bars.
        """
        ...

    def imap(
        self, fn: Callable[[T], R], items: Iterable[T], *, window: int | None = None
    ) -> Iterator[R]:
        """Results in input order, at most ``window`` items in flight."""
        ...

    def close(self) -> None:
        """Release the workers (a pool kept by ``with``, a Ray instance started here)."""
        ...

    def __enter__(self) -> Executor: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...


def _check_workers(workers: int) -> None:
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        msg = f"executor: workers must be >= 1, got {workers!r}"
        raise ExecutorError(msg)


@dataclass
class LocalExecutor:
    """A process pool of ``workers`` processes; ``workers=1`` runs in-process."""

    workers: int = 1
    preload: tuple[str, ...] = ()
    name: str = "local"
    _pool: ProcessPoolExecutor | None = field(default=None, init=False, repr=False)
    _depth: int = field(default=0, init=False, repr=False)

    def __post_init__(self) -> None:
        _check_workers(self.workers)

    @contextlib.contextmanager
    def _pool_for(self, n_items: int) -> Iterator[ProcessPoolExecutor]:
        if self._depth:  # inside ``with``: one pool for the executor's life
            if self._pool is None:
                self._pool = self._new_pool(self.workers)
            yield self._pool
            return
        pool = self._new_pool(min(self.workers, n_items))
        try:
            yield pool
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

    def _new_pool(self, n: int) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(
            max_workers=n,
            mp_context=mp_context(self.preload),
            initializer=watch_parent,
            initargs=(os.getpid(),),
        )

    def map(
        self,
        fn: Callable[[T], R],
        items: Iterable[T],
        *,
        on_result: Callable[[int, R], None] | None = None,
    ) -> list[R]:
        seq = list(items)
        if self.workers == 1 or len(seq) <= 1:
            out: list[R] = []
            for i, item in enumerate(seq):
                res = fn(item)
                if on_result is not None:
                    on_result(i, res)
                out.append(res)
            return out
        results: dict[int, R] = {}
        with self._pool_for(len(seq)) as pool:
            futures = {pool.submit(fn, item): i for i, item in enumerate(seq)}
            for fut in as_completed(futures):
                i = futures[fut]
                results[i] = _unwrap(fut.result)
                if on_result is not None:
                    on_result(i, results[i])
        return [results[i] for i in range(len(seq))]

    def imap(
        self, fn: Callable[[T], R], items: Iterable[T], *, window: int | None = None
    ) -> Iterator[R]:
        if self.workers == 1:
            for item in items:
                yield fn(item)
            return
        seq = list(items)
        if not seq:
            return
        limit = max(1, window if window is not None else 2 * self.workers)
        with self._pool_for(len(seq)) as pool:
            pending: collections.deque[Future[R]] = collections.deque()
            it = iter(seq)
            try:
                for item in it:
                    pending.append(pool.submit(fn, item))
                    if len(pending) >= limit:
                        break
                while pending:
                    fut = pending.popleft()
                    nxt = next(it, _END)
                    if nxt is not _END:
                        pending.append(pool.submit(fn, nxt))
                    yield _unwrap(fut.result)
            finally:
                for fut in pending:
                    fut.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> LocalExecutor:
        self._depth += 1
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._depth -= 1
        if self._depth == 0:
            self.close()


_END: Any = object()


def _unwrap(get: Callable[[], R]) -> R:
    """Re-raise a worker's DockrlError as itself; wrap anything else."""
    try:
        return get()
    except DockrlError:
        raise
    except Exception as err:  # a bug or a dead worker: keep the message short
        msg = f"executor: a worker failed: {type(err).__name__}: {err}"
        raise ExecutorError(msg) from err


def _call(fn: Callable[[T], R], item: T) -> R:
    """Ray task body: ``fn(item)`` (``fn`` travels as an argument, so any picklable
    callable works, e.g. a ``functools.partial``)."""
    return fn(item)


@dataclass
class RayExecutor:
    """Runs items as Ray tasks on an existing cluster (``address``) or a local one.

    ``workers`` caps the tasks in flight. Ray is an optional extra
    (``pip install 'dockrl[ray]'``).
    """

    workers: int = 2
    address: str | None = None
    name: str = "ray"
    _started_here: bool = field(default=False, init=False, repr=False)

    def __post_init__(self) -> None:
        _check_workers(self.workers)
        try:
            import ray
        except ImportError as err:
            msg = "executor ray: Ray is not installed (pip install 'dockrl[ray]')"
            raise ExecutorError(msg) from err
        if not ray.is_initialized():
            try:
                if self.address:
                    ray.init(address=self.address, log_to_driver=False)
                else:
                    ray.init(
                        num_cpus=self.workers,
                        include_dashboard=False,
                        log_to_driver=False,
                        runtime_env={"env_vars": {"PYTHONPATH": _pythonpath()}},
                    )
            except Exception as err:
                where = self.address or "a local instance"
                msg = f"executor ray: cannot connect to {where}: {err}"
                raise ExecutorError(msg) from err
            self._started_here = True

    def _stream(
        self, fn: Callable[[T], R], seq: list[T], limit: int, ordered: bool
    ) -> Iterator[tuple[int, R]]:
        import ray

        task: Any = ray.remote(_call)
        fn_ref = ray.put(fn)
        pending: dict[Any, int] = {}
        order: collections.deque[Any] = collections.deque()
        it: Iterator[tuple[int, T]] = iter(enumerate(seq))

        def submit_next() -> None:
            nxt = next(it, None)
            if nxt is not None:
                ref = task.remote(fn_ref, nxt[1])
                pending[ref] = nxt[0]
                order.append(ref)

        for _ in range(limit):
            submit_next()
        try:
            while pending:
                if ordered:
                    ref = order.popleft()
                else:
                    ref = ray.wait(list(pending), num_returns=1)[0][0]
                    order.remove(ref)
                i = pending.pop(ref)
                result = _unwrap(functools.partial(_ray_get, ray, ref))
                submit_next()
                yield i, result
        finally:
            for ref in pending:
                ray.cancel(ref)

    def map(
        self,
        fn: Callable[[T], R],
        items: Iterable[T],
        *,
        on_result: Callable[[int, R], None] | None = None,
    ) -> list[R]:
        seq = list(items)
        results: dict[int, R] = {}
        for i, res in self._stream(fn, seq, self.workers, ordered=False):
            results[i] = res
            if on_result is not None:
                on_result(i, res)
        return [results[i] for i in range(len(seq))]

    def imap(
        self, fn: Callable[[T], R], items: Iterable[T], *, window: int | None = None
    ) -> Iterator[R]:
        limit = max(1, window if window is not None else 2 * self.workers)
        for _, res in self._stream(fn, list(items), limit, ordered=True):
            yield res

    def close(self) -> None:
        if self._started_here:
            import ray

            ray.shutdown()
            self._started_here = False

    def shutdown(self) -> None:
        """Alias of :meth:`close`."""
        self.close()

    def __enter__(self) -> RayExecutor:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _ray_get(ray: Any, ref: Any) -> Any:
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as err:
        cause = err.as_instanceof_cause()
        if isinstance(cause, DockrlError):
            raise type(cause)(str(cause).splitlines()[0]) from err
        raise


def _pythonpath() -> str:
    """Make dockrl importable in Ray workers started from a source checkout."""
    here = str(Path(__file__).resolve().parent.parent)  # the checkout holding dockrl/
    parts = [here, *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))]
    return os.pathsep.join(parts)


#: executor name -> factory(workers, address)
EXECUTORS: dict[str, Callable[[int, str | None], Executor]] = {
    "local": lambda workers, address: LocalExecutor(workers=workers),
    "ray": lambda workers, address: RayExecutor(workers=workers, address=address),
}


def make_executor(name: str = "local", *, workers: int = 1, address: str | None = None) -> Executor:
    """Build an executor by name (``local`` or ``ray``)."""
    try:
        factory = EXECUTORS[name]
    except KeyError as err:
        msg = f"executor: unknown executor {name!r} (choose from {', '.join(sorted(EXECUTORS))})"
        raise ExecutorError(msg) from err
    return factory(workers, address)


@contextlib.contextmanager
def using_executor(
    executor: str | Executor | None, *, workers: int = 1, address: str | None = None
) -> Iterator[Executor]:
    """The executor a stage runs on: a given one (left open for its owner), or one
    built by name (``None`` = ``"local"``) for the ``with`` block and closed after it."""
    if executor is not None and not isinstance(executor, str):
        yield executor
        return
    with make_executor(executor or "local", workers=workers, address=address) as ex:
        yield ex


def chunked(seq: Sequence[T], n: int) -> list[list[T]]:
    """Split ``seq`` into ``n`` contiguous, nearly equal chunks (for batching).

    >>> chunked([1, 2, 3, 4, 5], 2)
    [[1, 2, 3], [4, 5]]
    """
    n = max(1, min(n, len(seq))) if seq else 1
    size, extra = divmod(len(seq), n)
    out, start = [], 0
    for k in range(n):
        stop = start + size + (1 if k < extra else 0)
        out.append(list(seq[start:stop]))
        start = stop
    return [c for c in out if c]

"""Executors: run independent work items on a local process pool or on Ray.

Every executor returns results in the order of its inputs, so anything
built from them (episode order in a dataset, evaluation tables) is the same
whatever the executor and the worker count. Work functions must be
module-level (picklable) and must derive their randomness from their item
(e.g. a per-episode seed), never from the worker they land on.

>>> ex = make_executor("local", workers=1)
>>> ex.map(abs, [-2, 3, -4])
[2, 3, 4]
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol, TypeVar

from dockrl.errors import DockrlError, ExecutorError

T = TypeVar("T")
R = TypeVar("R")


class Executor(Protocol):
    """What the stages need: an ordered, parallel ``map``."""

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


@dataclass
class LocalExecutor:
    """A process pool of ``workers`` processes; ``workers=1`` runs in-process."""

    workers: int = 1
    name: str = "local"

    def __post_init__(self) -> None:
        if self.workers < 1:
            msg = f"executor: workers must be >= 1, got {self.workers}"
            raise ExecutorError(msg)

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
        with ProcessPoolExecutor(max_workers=min(self.workers, len(seq))) as pool:
            futures = {pool.submit(fn, item): i for i, item in enumerate(seq)}
            from concurrent.futures import as_completed

            for fut in as_completed(futures):
                i = futures[fut]
                results[i] = _unwrap(fut.result)
                if on_result is not None:
                    on_result(i, results[i])
        return [results[i] for i in range(len(seq))]


def _unwrap(get: Callable[[], R]) -> R:
    """Re-raise a worker's DockrlError as itself; wrap anything else."""
    try:
        return get()
    except DockrlError:
        raise
    except Exception as err:  # a bug or a dead worker: keep the message short
        msg = f"executor: a worker failed: {type(err).__name__}: {err}"
        raise ExecutorError(msg) from err


@dataclass
class RayExecutor(AbstractContextManager["RayExecutor"]):
    """Runs items as Ray tasks on an existing cluster (``address``) or a local one.

    ``workers`` caps the tasks in flight. Ray is an optional extra
    (``pip install 'dockrl[ray]'``).
    """

    workers: int = 2
    address: str | None = None
    name: str = "ray"
    _started_here: bool = field(default=False, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.workers < 1:
            msg = f"executor: workers must be >= 1, got {self.workers}"
            raise ExecutorError(msg)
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

    def map(
        self,
        fn: Callable[[T], R],
        items: Iterable[T],
        *,
        on_result: Callable[[int, R], None] | None = None,
    ) -> list[R]:
        import ray

        remote_fn = ray.remote(fn)
        seq = list(items)
        results: dict[int, R] = {}
        pending: dict[Any, int] = {}
        it: Iterator[tuple[int, T]] = iter(enumerate(seq))

        def submit_next() -> bool:
            nxt = next(it, None)
            if nxt is None:
                return False
            pending[remote_fn.remote(nxt[1])] = nxt[0]
            return True

        for _ in range(self.workers):
            if not submit_next():
                break
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            ref = done[0]
            i = pending.pop(ref)
            results[i] = _unwrap(functools.partial(_ray_get, ray, ref))
            if on_result is not None:
                on_result(i, results[i])
            submit_next()
        return [results[i] for i in range(len(seq))]

    def shutdown(self) -> None:
        if self._started_here:
            import ray

            ray.shutdown()
            self._started_here = False

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.shutdown()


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
    here = str(Path(__file__).resolve().parent.parent)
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

from __future__ import annotations

import pytest

from dockrl.errors import ExecutorError, SpecError
from dockrl.executors import LocalExecutor, make_executor


def _square(x: int) -> int:
    return x * x


def _fail(x: int) -> int:
    if x == 2:
        raise SpecError(f"item {x}: bad")
    return x


def test_local_pool_keeps_input_order_for_any_worker_count():
    items = list(range(7))
    one = LocalExecutor(1).map(_square, items)
    two = LocalExecutor(2).map(_square, items)
    assert one == two == [x * x for x in items]


def test_progress_callback_sees_every_item():
    seen: list[int] = []
    LocalExecutor(2).map(_square, [1, 2, 3], on_result=lambda i, r: seen.append(i))
    assert sorted(seen) == [0, 1, 2]


def test_worker_dockrl_errors_propagate_as_themselves():
    with pytest.raises(SpecError, match="item 2: bad"):
        LocalExecutor(2).map(_fail, [1, 2, 3])


def test_unknown_executor_and_bad_workers():
    with pytest.raises(ExecutorError, match="unknown executor 'spark'"):
        make_executor("spark")
    with pytest.raises(ExecutorError, match="workers must be >= 1"):
        LocalExecutor(0)


@pytest.mark.slow
def test_ray_gives_the_local_results_and_leaves_the_shared_instance_running(ray_session):
    from dockrl.executors import RayExecutor

    items = list(range(9))
    with RayExecutor(workers=2) as ex:
        got = ex.map(_square, items)
        with pytest.raises(SpecError, match="item 2: bad"):
            ex.map(_fail, [1, 2, 3])
    assert got == LocalExecutor(2).map(_square, items)
    assert ray_session.is_initialized()  # not started here, so not shut down here


class _FakeRay:
    """Stands in for the ``ray`` module: records init / shutdown (no real start)."""

    def __init__(self, fail: Exception | None = None) -> None:
        self.up = False
        self.calls: list[tuple[str, dict[str, object]]] = []
        self.fail = fail

    def is_initialized(self) -> bool:
        return self.up

    def init(self, **kwargs: object) -> None:
        self.calls.append(("init", kwargs))
        if self.fail is not None:
            raise self.fail
        self.up = True

    def shutdown(self) -> None:
        self.calls.append(("shutdown", {}))
        self.up = False


def test_ray_executor_shuts_down_only_the_instance_it_started(monkeypatch):
    import sys

    from dockrl.executors import RayExecutor

    fake = _FakeRay()
    monkeypatch.setitem(sys.modules, "ray", fake)
    with RayExecutor(workers=3):
        assert fake.up
    (name, kwargs), (last, _) = fake.calls
    assert (name, kwargs["num_cpus"], kwargs["include_dashboard"], last) == (
        "init",
        3,
        False,
        "shutdown",
    )
    fake.calls.clear()
    fake.up = True  # already running (another owner's instance, or a cluster)
    with RayExecutor(workers=2):
        pass
    assert fake.calls == [] and fake.up
    fake.up = False
    RayExecutor(workers=1, address="ray://head:10001").close()
    assert fake.calls == [
        ("init", {"address": "ray://head:10001", "log_to_driver": False}),
        ("shutdown", {}),
    ]


def test_ray_executor_errors_are_one_line(monkeypatch):
    import sys

    from dockrl.executors import RayExecutor

    monkeypatch.setitem(sys.modules, "ray", _FakeRay(ConnectionError("no head at ray://x")))
    with pytest.raises(
        ExecutorError, match=r"^executor ray: cannot connect to ray://x: no head at ray://x$"
    ):
        RayExecutor(address="ray://x")
    with pytest.raises(ExecutorError, match=r"cannot connect to a local instance: no head"):
        RayExecutor()
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(
        ExecutorError, match=r"executor ray: Ray is not installed \(pip install 'dockrl\[ray\]'\)"
    ):
        RayExecutor()


def _pid(_: int) -> int:
    import os

    return os.getpid()


def test_imap_yields_in_input_order_for_any_worker_count():
    items = [5, 1, 4, 2, 3]
    assert list(LocalExecutor(1).imap(_square, items)) == [25, 1, 16, 4, 9]
    assert list(LocalExecutor(2).imap(_square, items, window=2)) == [25, 1, 16, 4, 9]


def test_in_process_imap_pulls_one_item_at_a_time():
    submitted: list[int] = []

    def items():
        for i in range(6):
            submitted.append(i)
            yield i

    ex = LocalExecutor(1)
    gen = ex.imap(_square, items())
    assert next(gen) == 0
    assert submitted == [0]  # in-process: one item at a time


def test_imap_window_bounds_submissions_on_a_pool():
    import concurrent.futures as cf

    calls: list[int] = []
    real_submit = cf.ProcessPoolExecutor.submit

    def counting_submit(self, fn, *args, **kwargs):
        calls.append(1)
        return real_submit(self, fn, *args, **kwargs)

    with LocalExecutor(2) as ex:
        cf.ProcessPoolExecutor.submit = counting_submit  # type: ignore[method-assign]
        try:
            gen = ex.imap(_square, range(10), window=3)
            assert next(gen) == 0
            assert len(calls) == 4  # 3 in flight, one more after the first result
            assert list(gen) == [x * x for x in range(1, 10)]
        finally:
            cf.ProcessPoolExecutor.submit = real_submit  # type: ignore[method-assign]
    assert len(calls) == 10


def test_with_block_keeps_one_pool_across_calls():
    with LocalExecutor(2) as ex:
        first = set(ex.map(_pid, range(8)))
        second = set(ex.map(_pid, range(8)))
    assert len(first | second) <= 2  # the same two worker processes serve both calls
    assert ex._pool is None  # closed at the end of the block


def test_using_executor_builds_by_name_and_leaves_a_given_one_open():
    from dockrl.executors import using_executor

    with using_executor("local", workers=2) as ex:
        assert (ex.name, ex.workers) == ("local", 2)
    mine = LocalExecutor(2)
    with mine, using_executor(mine) as ex:
        assert ex is mine
        ex.map(_square, [1, 2, 3])
        assert mine._pool is not None  # not closed by using_executor
    assert mine._pool is None


def test_worker_count_must_be_a_positive_int():
    with pytest.raises(ExecutorError, match="workers must be >= 1, got True"):
        LocalExecutor(True)


@pytest.mark.slow
def test_ray_imap_matches_local_order(ray_session):
    from dockrl.executors import RayExecutor

    with RayExecutor(workers=2) as ex:
        got = list(ex.imap(_square, [3, 1, 2], window=2))
    assert got == [9, 1, 4]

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


def test_ray_local_instance_gives_identical_results():
    ray = pytest.importorskip("ray") if not _require_ray() else __import__("ray")
    from dockrl.executors import RayExecutor

    items = list(range(9))
    with RayExecutor(workers=2) as ex:
        got = ex.map(_square, items)
        with pytest.raises(SpecError, match="item 2: bad"):
            ex.map(_fail, [1, 2, 3])
    assert got == LocalExecutor(2).map(_square, items)
    assert not ray.is_initialized()


def _require_ray() -> bool:
    """CI installs the ray extra; there a missing Ray is a failure, not a skip."""
    import os

    return os.environ.get("DOCKRL_REQUIRE_INTEROP") == "1"

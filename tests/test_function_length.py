"""No function in dockrl/pipeline or dockrl/datasets over 60 lines (read with ast).

``PENDING`` names the functions still over at the end of the "Rooms" session, each with
why it was not split then (another engineer mid-change in that file, or not reached).
It may only shrink: a listed function that is split (or removed) fails the test until
its entry is deleted, and a new long function fails it at once.
"""

from __future__ import annotations

import ast
from pathlib import Path

LIMIT = 60
REPO = Path(__file__).resolve().parents[1]
ROOTS = ("dockrl/pipeline", "dockrl/datasets")
PENDING: dict[str, str] = {}


def long_functions(source: str, name: str) -> dict[str, int]:
    """``name::function`` -> its length in lines, for those over :data:`LIMIT`."""
    out = {}
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            length = (node.end_lineno or node.lineno) - node.lineno + 1
            if length > LIMIT:
                out[f"{name}::{node.name}"] = length
    return out


def _found() -> dict[str, int]:
    found: dict[str, int] = {}
    for root in ROOTS:
        for path in sorted((REPO / root).rglob("*.py")):
            rel = path.relative_to(REPO).as_posix()
            found.update(long_functions(path.read_text(encoding="utf-8"), rel))
    return found


def test_no_new_function_over_the_limit() -> None:
    found = _found()
    assert sorted(set(found) - set(PENDING)) == []


def test_pending_only_shrinks() -> None:
    assert sorted(set(PENDING) - set(_found())) == []  # split: delete its entry


def test_the_length_counts_decorators_out_and_the_body_in() -> None:
    body = "\n".join(f"    x{i} = {i}" for i in range(LIMIT))
    assert long_functions(f"def f():\n{body}\n", "m.py") == {"m.py::f": LIMIT + 1}
    assert long_functions(f"def g():\n{body[: body.rindex(chr(10))]}\n", "m.py") == {}

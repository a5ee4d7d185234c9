"""No hand-written JSON read, rename-into-place, unknown-key check or dataset path literal
outside :mod:`dockrl.io` (and :mod:`dockrl.datasets.lerobot.info` for the paths).

The checks read the source with :mod:`ast`, so a comment or docstring does not count:

* ``json.load(...)`` anywhere; ``json.loads(X)`` where ``X`` is a ``.read_text()`` /
  ``.read_bytes()`` / ``.read()`` call or a name bound to one in the same function;
* ``os.replace`` / ``os.rename`` / ``shutil.move`` calls, ``P.rename(...)`` and the
  one-argument ``P.replace(dest)`` of :class:`pathlib.Path`;
* a name ``unknown...`` assigned ``set(...) - ...`` (an unknown-key check: use
  :func:`dockrl.io.table.check_keys`);
* the literals ``"meta/info.json"`` / ``"info.json"`` / ``"meta/dockrl.json"`` /
  ``"dockrl.json"`` (use ``INFO_PATH`` / ``SIDECAR_PATH``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2] / "dockrl"
READS = {"read_text", "read_bytes", "read"}
PATH_LITERALS = {"meta/info.json", "info.json", "meta/dockrl.json", "dockrl.json"}


def _is_attr_call(node: ast.AST, owner: str, names: set[str]) -> bool:
    return (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Attribute)
        and node.func.attr in names
        and isinstance(node.func.value, ast.Name)
        and node.func.value.id == owner
    )


def _is_read_call(node: ast.AST) -> bool:
    return (
        isinstance(node, ast.Call)
        and isinstance(node.func, ast.Attribute)
        and node.func.attr in READS
    )


def _read_names(func: ast.AST) -> set[str]:
    """Names bound to a ``.read_text()`` / ``.read_bytes()`` / ``.read()`` call in ``func``."""
    out: set[str] = set()
    for node in ast.walk(func):
        if isinstance(node, ast.Assign) and _is_read_call(node.value):
            out.update(t.id for t in node.targets if isinstance(t, ast.Name))
    return out


def _scopes(tree: ast.Module) -> list[ast.AST]:
    return [
        tree,
        *(n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)),
    ]


def problems(source: str, name: str) -> list[str]:
    """What in ``source`` (a module named ``name``) breaks the rules above."""
    tree = ast.parse(source)
    found: set[tuple[int, str]] = set()
    for scope in _scopes(tree):
        read_names = _read_names(scope)
        for node in ast.walk(scope):
            if _is_attr_call(node, "json", {"load"}):
                found.add((node.lineno, "json.load of a file"))
            if _is_attr_call(node, "json", {"loads"}):
                assert isinstance(node, ast.Call)
                arg = node.args[0] if node.args else None
                if arg is not None and (
                    _is_read_call(arg) or (isinstance(arg, ast.Name) and arg.id in read_names)
                ):
                    found.add((node.lineno, "json.loads of a file's text"))
    for node in ast.walk(tree):
        if _is_attr_call(node, "os", {"replace", "rename"}) or _is_attr_call(
            node, "shutil", {"move"}
        ):
            found.add((node.lineno, "rename into place by hand"))
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            attr = node.func.attr
            one_arg = len(node.args) == 1 and not node.keywords
            if attr == "rename" or (attr == "replace" and one_arg):
                found.add((node.lineno, f"Path.{attr} by hand"))
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.BinOp):
            names = [t.id for t in node.targets if isinstance(t, ast.Name)]
            if any(n.startswith("unknown") for n in names) and isinstance(node.value.op, ast.Sub):
                found.add((node.lineno, "unknown-key check by hand"))
        if (
            isinstance(node, ast.Constant)
            and node.value in PATH_LITERALS
            and name != "dockrl/datasets/lerobot/info.py"
        ):
            found.add((node.lineno, f"literal {node.value!r}"))
    return [f"{name}:{line}: {what}" for line, what in sorted(found)]


def _modules() -> list[Path]:
    return sorted(p for p in ROOT.rglob("*.py") if "io" not in p.relative_to(ROOT).parts[:1])


def test_no_hand_written_json_reads_renames_key_checks_or_path_literals() -> None:
    found = []
    for path in _modules():
        rel = path.relative_to(ROOT.parent).as_posix()
        found += problems(path.read_text(encoding="utf-8"), rel)
    assert found == []


@pytest.mark.parametrize(
    ("source", "what"),
    [
        ("import json\ndef f(p):\n    return json.loads(p.read_text())\n", "json.loads of a file"),
        (
            "import json\ndef f(p):\n    t = p.read_bytes()\n    return json.loads(t)\n",
            "json.loads",
        ),
        ("import json\ndef f(fh):\n    return json.load(fh)\n", "json.load of a file"),
        ("import os\nos.replace(a, b)\n", "rename into place by hand"),
        ("tmp.replace(path)\n", "Path.replace by hand"),
        ("tmp.rename(path)\n", "Path.rename by hand"),
        ("unknown = set(raw) - KEYS\n", "unknown-key check by hand"),
        ("p = root / 'meta' / 'info.json'\n", "literal 'info.json'"),
        ("p = 'meta/dockrl.json'\n", "literal 'meta/dockrl.json'"),
    ],
)
def test_each_rule_catches_its_planted_example(source: str, what: str) -> None:
    (problem,) = problems(source, "dockrl/x.py")
    assert what in problem


def test_what_is_not_a_file_read_or_a_rename_passes() -> None:
    ok = (
        "import json, dataclasses\n"
        "def f(msg, s):\n"
        "    a = json.loads(bytes(msg.data))\n"
        "    b = s.replace('<', '&lt;')\n"
        "    return dataclasses.replace(a, x=1), b\n"
    )
    assert problems(ok, "dockrl/x.py") == []

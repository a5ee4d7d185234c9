"""Tests of dockrl.errors: one hierarchy under DockrlError, defined only there."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import dockrl
from dockrl import errors


def test_every_error_class_is_a_dockrl_error_with_a_docstring() -> None:
    classes = [
        c for _, c in inspect.getmembers(errors, inspect.isclass) if c.__module__ == errors.__name__
    ]
    assert len(classes) > 10
    for cls in classes:
        assert issubclass(cls, errors.DockrlError), cls
        assert cls.__doc__ and "\n" not in cls.__doc__.strip(), cls


def test_no_public_exception_class_is_defined_outside_errors_py() -> None:
    # private control-flow exceptions (e.g. ingest's _Restart) never reach users
    root = Path(dockrl.__file__).parent
    strays = []
    for path in root.rglob("*.py"):
        if path.name == "errors.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (
                isinstance(node, ast.ClassDef)
                and not node.name.startswith("_")
                and any(
                    isinstance(b, ast.Name) and (b.id.endswith("Error") or b.id == "Exception")
                    for b in node.bases
                )
            ):
                strays.append(f"{path.relative_to(root)}:{node.name}")
    assert strays == []

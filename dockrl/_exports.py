"""Lazy front doors: a package's ``__getattr__`` that imports an exported name on first use.

Each sub-package's ``__init__`` lists ``_EXPORTS`` (name -> defining module)
and sets ``__getattr__ = lazy_exports(__name__, _EXPORTS)``, so importing one
module of a package does not import all of them (PEP 562).

>>> get = lazy_exports("pkg", {"dumps": "json"})
>>> get("dumps").__name__
'dumps'
>>> get("nope")
Traceback (most recent call last):
AttributeError: module 'pkg' has no attribute 'nope'
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(package: str, exports: Mapping[str, str]) -> Callable[[str], Any]:
    """The module ``__getattr__`` of ``package`` for its ``exports``."""

    def __getattr__(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            msg = f"module {package!r} has no attribute {name!r}"
            raise AttributeError(msg)
        return getattr(importlib.import_module(module), name)

    return __getattr__

"""Typed access to one table of a config file, rejecting unknown keys with one message.

A config table (of a topic map, a discretizer spec, a pipeline or sweep file,
a stage's parameters) is read through :class:`Table` or, when only its keys
are checked, :func:`check_keys`; both word an unknown key the same way::

    SOURCE: PREFIX.KEY: unknown key (allowed: ['a', 'b'])

>>> from dockrl.errors import ConfigError
>>> t = Table({"rate": 2}, "run.toml", "pipeline", {"rate", "name"}, ConfigError)
>>> t.get("rate", float), t.get("name", str, "x")
(2.0, 'x')
>>> check_keys({"rat": 2}, {"rate"}, "run.toml", "pipeline", ConfigError)
Traceback (most recent call last):
...
dockrl.errors.ConfigError: run.toml: pipeline.rat: unknown key (allowed: ['rate'])
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from typing import Any

from dockrl.errors import DockrlError


def key_path(prefix: str, name: str) -> str:
    """``PREFIX.NAME``, or ``NAME`` at the top level."""
    return f"{prefix}.{name}" if prefix else name


def check_keys(
    table: Mapping[str, Any],
    allowed: Collection[str],
    source: str,
    prefix: str,
    error: type[DockrlError],
    *,
    what: str = "key",
) -> None:
    """``error`` naming the first (sorted) key of ``table`` not in ``allowed``, if any."""
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        msg = (
            f"{source}: {key_path(prefix, unknown[0])}: unknown {what} (allowed: {sorted(allowed)})"
        )
        raise error(msg)


class Table:
    """One table of ``source`` at ``prefix``: a mapping with only ``allowed`` keys.

    Errors are ``error("SOURCE: PREFIX.KEY: TEXT")``.
    """

    def __init__(
        self,
        data: Any,
        source: str,
        prefix: str,
        allowed: Collection[str],
        error: type[DockrlError],
    ) -> None:
        self.source = source
        self.prefix = prefix
        self.error = error
        if not isinstance(data, Mapping):
            raise self.fail("", f"expected a table, got {type(data).__name__}")
        check_keys(data, allowed, source, prefix, error)
        self.data: Mapping[str, Any] = data

    def key(self, name: str) -> str:
        """The dotted path of key ``name`` of this table."""
        return key_path(self.prefix, name)

    def fail(self, name: str, text: str) -> DockrlError:
        """The error for key ``name`` (the table itself when empty)."""
        return self.error(f"{self.source}: {self.key(name) if name else self.prefix}: {text}")

    def has(self, name: str) -> bool:
        """True when the table gives ``name``."""
        return name in self.data

    def get(self, name: str, kind: type, default: Any = None, *, required: bool = False) -> Any:
        """The value of ``name`` checked to be a ``kind`` (an int is fine for a float; a bool
        is not a number); ``default`` when absent, or an error when ``required``."""
        if name not in self.data:
            if required:
                raise self.fail(name, "missing")
            return default
        value = self.data[name]
        ok = isinstance(value, kind) and not (kind in (int, float) and isinstance(value, bool))
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value, ok = float(value), True
        if not ok:
            raise self.fail(name, f"expected {kind.__name__}, got {value!r}")
        return value

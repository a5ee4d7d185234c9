"""Tests of dockrl.io.table: one message for an unknown key, typed access to a table."""

from __future__ import annotations

import pytest

from dockrl.errors import ConfigError, SpecError
from dockrl.io.table import Table, check_keys


def test_check_keys_names_the_first_unknown_key_and_what_is_allowed() -> None:
    check_keys({"a": 1}, {"a", "b"}, "f.toml", "x", ConfigError)
    with pytest.raises(
        ConfigError, match=r"^f\.toml: x\.c: unknown key \(allowed: \['a', 'b'\]\)$"
    ):
        check_keys({"d": 1, "c": 2, "a": 3}, {"b", "a"}, "f.toml", "x", ConfigError)
    with pytest.raises(SpecError, match=r"^f\.toml: axes: unknown table \(allowed: \['grid'\]\)$"):
        check_keys({"axes": {}}, ("grid",), "f.toml", "", SpecError, what="table")


def test_table_rejects_a_non_table_and_unknown_keys() -> None:
    with pytest.raises(ConfigError, match=r"^f: state: expected a table, got list$"):
        Table([1], "f", "state", {"a"}, ConfigError)
    with pytest.raises(ConfigError, match=r"^f: state\.b: unknown key"):
        Table({"b": 1}, "f", "state", {"a"}, ConfigError)


def test_table_get_checks_types() -> None:
    t = Table({"n": 3, "flag": True, "s": "x"}, "f", "", {"n", "flag", "s", "m"}, ConfigError)
    assert t.get("n", float) == 3.0 and isinstance(t.get("n", float), float)
    assert t.get("m", int, 7) == 7 and t.has("s") and not t.has("m")
    assert t.key("n") == "n" and Table({}, "f", "p", (), ConfigError).key("n") == "p.n"
    with pytest.raises(ConfigError, match=r"^f: flag: expected int, got True$"):
        t.get("flag", int)
    with pytest.raises(ConfigError, match=r"^f: m: missing$"):
        t.get("m", int, required=True)
    with pytest.raises(ConfigError, match=r"^f: s: expected float, got 'x'$"):
        t.get("s", float)

"""The discretizer spec: state variables, their ranges, bins and absent values.

:class:`VariableSpec` and :class:`DiscretizerSpec` validate a spec dict (or
TOML file) with one-line :class:`~dockrl.errors.SpecError` messages naming
the spec and the field; :class:`dockrl.datasets.spec.discretizer.Discretizer`
is built from a :class:`DiscretizerSpec` (and re-exports these names).

>>> raw = {"variables": [{"name": "x", "range": [0, 4], "integer": True}]}
>>> spec = DiscretizerSpec.from_dict(raw)
>>> spec.variables[0].n_bins, spec.variables[0].size
(5, 5)
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dockrl.datasets.spec.action_map import finite_float, spec_error
from dockrl.errors import SpecError
from dockrl.io.table import check_keys
from dockrl.io.tomlio import read_toml_file

#: Out-of-range policies a variable may use.
OUT_OF_RANGE_POLICIES = ("clip", "drop", "error")

_VARIABLE_KEYS = {
    "name",
    "feature",
    "component",
    "range",
    "bins",
    "integer",
    "out_of_range",
    "absent",
    "absent_flag",
    "unit",
}


@dataclass(frozen=True)
class AbsentFlag:
    """A dataset field that marks a variable absent: absent where ``value == absent_when``."""

    feature: str
    component: str | None = None
    absent_when: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (JSON/TOML friendly)."""
        out: dict[str, Any] = {"feature": self.feature, "absent_when": self.absent_when}
        if self.component is not None:
            out["component"] = self.component
        return out


@dataclass(frozen=True)
class VariableSpec:
    """One discretized state variable.

    ``edges`` holds all ``n_bins + 1`` edges (``edges[0] == lo``,
    ``edges[-1] == hi``). ``bins`` records how the spec gave them: an int
    count or the explicit edges (kept for a faithful ``to_dict``).
    ``integer`` variables have one bin per integer in ``[lo, hi]`` (edges at
    half-integers, centres exactly the integers).
    """

    name: str
    lo: float
    hi: float
    edges: tuple[float, ...]
    bins: int | tuple[float, ...]
    feature: str = "observation.state"
    component: str = ""
    integer: bool = False
    out_of_range: str = "clip"
    absent: bool = False
    absent_flag: AbsentFlag | None = None
    unit: str | None = None

    @property
    def n_bins(self) -> int:
        """Number of range bins (the absent value excluded)."""
        return len(self.edges) - 1

    @property
    def size(self) -> int:
        """Number of values: range bins plus one when ``absent``."""
        return self.n_bins + (1 if self.absent else 0)

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any], where: str = "<spec>") -> VariableSpec:
        """Validate one ``[[variables]]`` table; ``where`` prefixes error messages."""
        name = raw.get("name")
        if not isinstance(name, str) or not name:
            raise spec_error(where, "name", "must be a non-empty string")
        check_keys(raw, _VARIABLE_KEYS, where, "", SpecError)
        feature = raw.get("feature", "observation.state")
        if not isinstance(feature, str) or not feature:
            raise spec_error(where, "feature", "must be a non-empty string")
        component = raw.get("component", name)
        if not isinstance(component, str) or not component:
            raise spec_error(where, "component", "must be a non-empty string")
        policy = raw.get("out_of_range", "clip")
        if policy not in OUT_OF_RANGE_POLICIES:
            raise spec_error(where, "out_of_range", f"{policy!r} not in {OUT_OF_RANGE_POLICIES}")
        absent = raw.get("absent", False)
        if not isinstance(absent, bool):
            raise spec_error(where, "absent", "must be true or false")
        integer = raw.get("integer", False)
        if not isinstance(integer, bool):
            raise spec_error(where, "integer", "must be true or false")
        unit = raw.get("unit")
        if unit is not None and not isinstance(unit, str):
            raise spec_error(where, "unit", "must be a string")
        flag = _parse_flag(raw.get("absent_flag"), where)
        if flag is not None and not absent:
            raise spec_error(where, "absent_flag", "needs absent = true")
        lo, hi, edges, bins = _parse_bins(raw, integer, where)
        return cls(
            name=name,
            lo=lo,
            hi=hi,
            edges=edges,
            bins=bins,
            feature=feature,
            component=component,
            integer=integer,
            out_of_range=policy,
            absent=absent,
            absent_flag=flag,
            unit=unit,
        )

    def to_dict(self) -> dict[str, Any]:
        """The spec table this variable came from (round-trips through ``from_dict``)."""
        out: dict[str, Any] = {
            "name": self.name,
            "feature": self.feature,
            "component": self.component,
            "range": [self.lo, self.hi],
            "out_of_range": self.out_of_range,
            "absent": self.absent,
        }
        if self.integer:
            out["integer"] = True
        else:
            out["bins"] = self.bins if isinstance(self.bins, int) else list(self.bins)
        if self.absent_flag is not None:
            out["absent_flag"] = self.absent_flag.to_dict()
        if self.unit is not None:
            out["unit"] = self.unit
        return out


def _parse_flag(raw: Any, where: str) -> AbsentFlag | None:
    if raw is None:
        return None
    if not isinstance(raw, Mapping) or not isinstance(raw.get("feature"), str):
        raise spec_error(where, "absent_flag", "must be a table with a string 'feature'")
    component = raw.get("component")
    if component is not None and not isinstance(component, str):
        raise spec_error(where, "absent_flag.component", "must be a string")
    when = finite_float(raw.get("absent_when", 0.0), where, "absent_flag.absent_when")
    return AbsentFlag(feature=raw["feature"], component=component, absent_when=when)


def _parse_bins(
    raw: Mapping[str, Any], integer: bool, where: str
) -> tuple[float, float, tuple[float, ...], int | tuple[float, ...]]:
    rng = raw.get("range")
    lo = hi = math.nan
    if rng is not None:
        if not isinstance(rng, Sequence) or isinstance(rng, str) or len(rng) != 2:
            raise spec_error(where, "range", f"must be [lo, hi], got {rng!r}")
        lo = finite_float(rng[0], where, "range")
        hi = finite_float(rng[1], where, "range")
        if lo >= hi:
            raise spec_error(where, "range", f"needs lo < hi, got [{lo}, {hi}]")
    bins = raw.get("bins")
    if integer:
        if rng is None:
            raise spec_error(where, "range", "an integer variable needs range = [lo, hi]")
        if bins is not None:
            raise spec_error(where, "bins", "integer variables get one bin per integer; omit bins")
        if lo != int(lo) or hi != int(hi):
            raise spec_error(
                where, "range", f"an integer variable needs integer bounds, got [{lo}, {hi}]"
            )
        n = int(hi - lo) + 1
        edges = tuple(float(e) for e in np.arange(n + 1, dtype=np.float64) + lo - 0.5)
        return lo, hi, edges, n
    if bins is None:
        raise spec_error(where, "bins", "missing (a count or a list of increasing edges)")
    if isinstance(bins, bool):
        raise spec_error(where, "bins", f"must be a count or a list of edges, got {bins!r}")
    if isinstance(bins, int):
        if bins < 1:
            raise spec_error(where, "bins", f"needs at least 1 bin, got {bins}")
        if rng is None:
            raise spec_error(where, "range", "a bin count needs range = [lo, hi]")
        edges = tuple(float(e) for e in np.linspace(lo, hi, bins + 1))
        return lo, hi, edges, bins
    if not isinstance(bins, Sequence) or isinstance(bins, str):
        raise spec_error(where, "bins", f"must be a count or a list of edges, got {bins!r}")
    edge_list = tuple(finite_float(e, where, "bins") for e in bins)
    if len(edge_list) < 2:
        raise spec_error(where, "bins", "explicit edges need at least 2 values")
    if any(b <= a for a, b in itertools.pairwise(edge_list)):
        raise spec_error(where, "bins", f"edges must be strictly increasing, got {list(edge_list)}")
    if rng is not None and (edge_list[0] != lo or edge_list[-1] != hi):
        raise spec_error(
            where, "bins", f"edges span [{edge_list[0]}, {edge_list[-1]}] but range is [{lo}, {hi}]"
        )
    return edge_list[0], edge_list[-1], edge_list, edge_list


@dataclass(frozen=True)
class DiscretizerSpec:
    """The ordered state variables of a discretizer, plus an optional preset name."""

    variables: tuple[VariableSpec, ...]
    name: str | None = None

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any], where: str = "<spec>") -> DiscretizerSpec:
        """Validate ``{"variables": [...], "name": ...}`` (other keys are ignored)."""
        variables = raw.get("variables")
        if not isinstance(variables, Sequence) or isinstance(variables, str) or not variables:
            raise spec_error(where, "variables", "must be a non-empty list of tables")
        parsed: list[VariableSpec] = []
        for i, var in enumerate(variables):
            if not isinstance(var, Mapping):
                raise spec_error(where, f"variables[{i}]", "must be a table")
            parsed.append(VariableSpec.from_dict(var, f"{where}: variables[{i}]"))
        names = [v.name for v in parsed]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise spec_error(where, "variables", f"duplicate variable name {dupes[0]!r}")
        name = raw.get("name")
        if name is not None and not isinstance(name, str):
            raise spec_error(where, "name", "must be a string")
        return cls(variables=tuple(parsed), name=name)

    @classmethod
    def from_toml(cls, path: str | Path) -> DiscretizerSpec:
        """Read the ``[[variables]]`` of a spec TOML file."""
        return cls.from_dict(read_toml(path), str(path))

    def to_dict(self) -> dict[str, Any]:
        """JSON/TOML-friendly dict; ``from_dict(to_dict())`` rebuilds the same spec."""
        out: dict[str, Any] = {"variables": [v.to_dict() for v in self.variables]}
        if self.name is not None:
            out["name"] = self.name
        return out


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a spec TOML file; SpecError naming the file when unreadable or invalid."""
    return read_toml_file(path, "spec", SpecError)

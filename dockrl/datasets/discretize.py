"""State discretization and action maps: one :class:`Discretizer` everywhere.

A spec (TOML or dict) lists the state variables; each variable reads one
component of one feature (``feature = "observation.state"``,
``component = "d"``), has a range ``[lo, hi]`` cut into ``bins`` (a count
of uniform bins or explicit increasing edges), an out-of-range policy
(``clip`` | ``drop`` | ``error``) and optionally one extra *absent* value
(the paper's 11th value per landmark, "not detected"), which is always the
LAST bin index of that variable and which NaN maps to.

Like Gymnasium's ``DiscretizeObservation`` the inner edges are computed once
and infinite bounds are rejected; unlike it the flat index is row-major
``np.ravel_multi_index`` over ``shape`` (absent values included).

>>> disc = Discretizer.integer_grid({"x": (0, 24), "y": (0, 24)})
>>> disc.shape, disc.n_states
((25, 25), 625)
>>> bins, index = disc.transform(np.array([3.0, 4.0]))
>>> bins.tolist(), int(index)
([3, 4], 79)
>>> disc.centers(bins).tolist()
[3.0, 4.0]

Bin ``i`` of a variable is ``[e_i, e_{i+1})``; the last bin also holds
``hi`` (integer variables span ``[lo - 0.5, hi + 0.5]``, so a value rounds
to its cell). Under ``clip`` a value outside that span goes to the first or
last bin; under ``error`` :meth:`Discretizer.transform` raises
:class:`~dockrl.errors.SpecError`; under ``drop`` ``transform`` clips (a
running policy cannot skip a frame) and :meth:`Discretizer.keep_mask`
reports the frames the ``discretize`` stage drops. A NaN in a variable
without an absent value is out of range: dropped under ``drop``, an error
otherwise.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dockrl.datasets.action_map import ActionMap, finite_float, spec_error
from dockrl.errors import SpecError

#: Out-of-range policies a variable may use.
OUT_OF_RANGE_POLICIES = ("clip", "drop", "error")

#: Names of the built-in presets (``dockrl/datasets/presets/<name>.toml``).
PRESETS = ("gridworld-25", "dock-forward", "dock-backward")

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
        unknown = sorted(set(raw) - _VARIABLE_KEYS)
        if unknown:
            raise spec_error(where, unknown[0], f"unknown key (allowed: {sorted(_VARIABLE_KEYS)})")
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
        return cls.from_dict(_read_toml(path), str(path))

    def to_dict(self) -> dict[str, Any]:
        """JSON/TOML-friendly dict; ``from_dict(to_dict())`` rebuilds the same spec."""
        out: dict[str, Any] = {"variables": [v.to_dict() for v in self.variables]}
        if self.name is not None:
            out["name"] = self.name
        return out


def _read_toml(path: str | Path) -> dict[str, Any]:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as err:
        msg = f"{path}: cannot read spec: {err.strerror or err}"
        raise SpecError(msg) from err
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        msg = f"{path}: not valid TOML: {err}"
        raise SpecError(msg) from err


class Discretizer:
    """Maps continuous states ``(..., n)`` to per-variable bins and a flat row-major index.

    >>> spec = DiscretizerSpec.from_dict({"variables": [
    ...     {"name": "size", "range": [13.0, 40.0], "bins": 10, "absent": True},
    ...     {"name": "pan", "range": [0.0, 1.0], "bins": 2}]})
    >>> disc = Discretizer(spec)
    >>> disc.shape, disc.absent_bin
    ((11, 2), (10, None))
    >>> bins, index = disc.transform(np.array([[13.0, 0.2], [np.nan, 0.9], [99.0, 1.0]]))
    >>> bins.tolist(), index.tolist()
    ([[0, 0], [10, 1], [9, 1]], [0, 21, 19])
    >>> disc.centers(np.array([10, 1])).tolist()
    [nan, 0.75]
    """

    def __init__(self, spec: DiscretizerSpec) -> None:
        self.spec = spec
        self._inner = [np.asarray(v.edges[1:-1], dtype=np.float64) for v in spec.variables]
        # in range = inside the outer edges ([lo, hi]; [lo - 0.5, hi + 0.5] for integers)
        self._lo = np.array([v.edges[0] for v in spec.variables], dtype=np.float64)
        self._hi = np.array([v.edges[-1] for v in spec.variables], dtype=np.float64)
        self._n_bins = np.array([v.n_bins for v in spec.variables], dtype=np.int64)
        self._centers = [
            np.asarray(v.edges, dtype=np.float64)[:-1] + np.diff(np.asarray(v.edges)) / 2.0
            for v in spec.variables
        ]

    # -- construction ---------------------------------------------------
    @classmethod
    def from_dict(cls, raw: Mapping[str, Any], where: str = "<spec>") -> Discretizer:
        """Build from a spec dict (e.g. ``meta/dockrl.json["discretizer"]``)."""
        return cls(DiscretizerSpec.from_dict(raw, where))

    @classmethod
    def from_toml(cls, path: str | Path) -> Discretizer:
        """Build from a spec TOML file."""
        return cls(DiscretizerSpec.from_toml(path))

    @classmethod
    def from_preset(cls, name: str) -> Discretizer:
        """Build one of :data:`PRESETS`."""
        return load_preset(name).discretizer

    @classmethod
    def integer_grid(
        cls,
        ranges: Mapping[str, tuple[int, int]],
        feature: str = "observation.state",
        out_of_range: str = "error",
    ) -> Discretizer:
        """One bin per integer of each inclusive range (the grid world's cells).

        Equals the ``gridworld-25`` preset's variables for ``{"x": (0, 24), "y": (0, 24)}``.

        >>> Discretizer.integer_grid({"x": (0, 4), "y": (1, 3)}).shape
        (5, 3)
        """
        variables = [
            {
                "name": n,
                "feature": feature,
                "range": [lo, hi],
                "integer": True,
                "out_of_range": out_of_range,
            }
            for n, (lo, hi) in ranges.items()
        ]
        return cls.from_dict({"variables": variables}, "<integer_grid>")

    def to_dict(self) -> dict[str, Any]:
        """The spec as a dict (what ``meta/dockrl.json["discretizer"]`` stores)."""
        return self.spec.to_dict()

    # -- properties -----------------------------------------------------
    @property
    def variables(self) -> tuple[VariableSpec, ...]:
        """The variable specs, in state order."""
        return self.spec.variables

    @property
    def names(self) -> tuple[str, ...]:
        """Variable names, in state order."""
        return tuple(v.name for v in self.spec.variables)

    @property
    def shape(self) -> tuple[int, ...]:
        """Values per variable (absent value included)."""
        return tuple(v.size for v in self.spec.variables)

    @property
    def n_states(self) -> int:
        """Number of discrete states (product of :attr:`shape`)."""
        return int(np.prod(self.shape))

    @property
    def n_vars(self) -> int:
        """Number of state variables."""
        return len(self.spec.variables)

    @property
    def absent_bin(self) -> tuple[int | None, ...]:
        """Per variable: the index of its absent value (its last bin), or None."""
        return tuple(v.n_bins if v.absent else None for v in self.spec.variables)

    @property
    def edges(self) -> tuple[NDArray[np.float64], ...]:
        """Per variable: all ``n_bins + 1`` edges."""
        return tuple(np.asarray(v.edges, dtype=np.float64) for v in self.spec.variables)

    def space(self, *, flat: bool = False) -> Any:
        """The Gymnasium space of the bins: ``MultiDiscrete(shape)`` or ``Discrete(n_states)``.

        >>> Discretizer.integer_grid({"x": (0, 24), "y": (0, 24)}).space(flat=True)
        Discrete(625)
        """
        from gymnasium import spaces

        if flat:
            return spaces.Discrete(self.n_states)
        return spaces.MultiDiscrete(np.asarray(self.shape, dtype=np.int64))

    def __repr__(self) -> str:
        return f"Discretizer(names={self.names}, shape={self.shape})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Discretizer) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(repr(self.to_dict()))

    # -- mapping --------------------------------------------------------
    def _states(self, states: ArrayLike) -> NDArray[np.float64]:
        arr = np.asarray(states, dtype=np.float64)
        if arr.ndim == 0 or arr.shape[-1] != self.n_vars:
            msg = (
                f"discretizer: states: last axis must have {self.n_vars} values"
                f" {self.names}, got shape {arr.shape}"
            )
            raise SpecError(msg)
        return arr

    def _out_of_range(self, arr: NDArray[np.float64]) -> NDArray[np.bool_]:
        nan = np.isnan(arr)
        with np.errstate(invalid="ignore"):
            out = (arr < self._lo) | (arr > self._hi)
        absent = np.array([v.absent for v in self.spec.variables], dtype=bool)
        return np.asarray(out | (nan & ~absent), dtype=bool)

    def keep_mask(self, states: ArrayLike) -> NDArray[np.bool_]:
        """``(...)`` bool: False where a ``drop`` variable is out of range (or NaN, no absent).

        >>> d = Discretizer.from_dict({"variables": [
        ...     {"name": "a", "range": [0, 1], "bins": 2, "out_of_range": "drop"}]})
        >>> d.keep_mask(np.array([[0.5], [2.0], [np.nan]])).tolist()
        [True, False, False]
        """
        arr = self._states(states)
        drop = np.array([v.out_of_range == "drop" for v in self.spec.variables], dtype=bool)
        return np.asarray(~np.any(self._out_of_range(arr) & drop, axis=-1), dtype=bool)

    def digitize(self, states: ArrayLike) -> NDArray[np.int64]:
        """Per-variable bins ``(..., n)`` int64 (see :meth:`transform`)."""
        arr = self._states(states)
        bad = self._out_of_range(arr)
        bins = np.empty(arr.shape, dtype=np.int64)
        for j, var in enumerate(self.spec.variables):
            col = arr[..., j]
            nan = np.isnan(col)
            if var.out_of_range == "error" and np.any(bad[..., j]):
                first = float(col[bad[..., j]].flat[0])
                msg = (
                    f"discretizer: {var.name}: value {first} outside"
                    f" [{var.edges[0]}, {var.edges[-1]}]"
                    " (out_of_range = 'error')"
                )
                raise SpecError(msg)
            if np.any(nan) and not var.absent and var.out_of_range != "drop":
                msg = f"discretizer: {var.name}: NaN but the variable has no absent value"
                raise SpecError(msg)
            idx = np.searchsorted(self._inner[j], np.where(nan, var.lo, col), side="right")
            idx = np.clip(idx, 0, var.n_bins - 1)
            if var.absent:
                idx = np.where(nan, var.n_bins, idx)
            bins[..., j] = idx
        return bins

    def ravel(self, bins: ArrayLike) -> NDArray[np.int64]:
        """Flat row-major index ``(...)`` of bins ``(..., n)``.

        >>> Discretizer.integer_grid({"x": (0, 24), "y": (0, 24)}).ravel([[1, 2]]).tolist()
        [27]
        """
        b = np.asarray(bins, dtype=np.int64)
        if b.ndim == 0 or b.shape[-1] != self.n_vars:
            msg = (
                f"discretizer: bins: last axis must have {self.n_vars} values, got shape {b.shape}"
            )
            raise SpecError(msg)
        try:
            flat = np.ravel_multi_index(tuple(np.moveaxis(b, -1, 0)), self.shape)
        except ValueError as err:
            msg = f"discretizer: bins: outside shape {self.shape}"
            raise SpecError(msg) from err
        return np.asarray(flat, dtype=np.int64)

    def unravel(self, index: ArrayLike) -> NDArray[np.int64]:
        """Bins ``(..., n)`` of flat indices ``(...)`` (inverse of :meth:`ravel`).

        >>> Discretizer.integer_grid({"x": (0, 24), "y": (0, 24)}).unravel(27).tolist()
        [1, 2]
        """
        idx = np.asarray(index, dtype=np.int64)
        if np.any((idx < 0) | (idx >= self.n_states)):
            msg = f"discretizer: index: outside [0, {self.n_states})"
            raise SpecError(msg)
        parts = np.unravel_index(idx, self.shape)
        return np.stack([np.asarray(p, dtype=np.int64) for p in parts], axis=-1)

    def transform(self, states: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """``states (..., n)`` -> ``(bins (..., n) int64, index (...) int64)``."""
        bins = self.digitize(states)
        return bins, self.ravel(bins)

    def centers(self, bins: ArrayLike) -> NDArray[np.float64]:
        """Cell centres ``(..., n)`` float64 of bins ``(..., n)``; NaN for the absent value."""
        b = np.asarray(bins, dtype=np.int64)
        if b.ndim == 0 or b.shape[-1] != self.n_vars:
            msg = (
                f"discretizer: bins: last axis must have {self.n_vars} values, got shape {b.shape}"
            )
            raise SpecError(msg)
        out = np.empty(b.shape, dtype=np.float64)
        for j, var in enumerate(self.spec.variables):
            col = b[..., j]
            if np.any((col < 0) | (col >= var.size)):
                msg = f"discretizer: bins: {var.name} outside [0, {var.size})"
                raise SpecError(msg)
            table = np.append(self._centers[j], np.nan) if var.absent else self._centers[j]
            out[..., j] = table[col]
        return out

    def variable_index(self, name: str) -> int:
        """Position of variable ``name`` in the state vector."""
        try:
            return self.names.index(name)
        except ValueError as err:
            msg = f"discretizer: {name!r}: not a variable (variables: {list(self.names)})"
            raise SpecError(msg) from err


@dataclass(frozen=True)
class SpecBundle:
    """What a spec file holds: discretizer, action map, the raw ``[augment]`` table."""

    discretizer: Discretizer
    actions: ActionMap
    augment: Mapping[str, Any]
    source: str

    @property
    def spec(self) -> DiscretizerSpec:
        """The discretizer's spec."""
        return self.discretizer.spec

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any], where: str = "<spec>") -> SpecBundle:
        """Validate a whole spec (``variables``, ``actions``, optional ``augment``)."""
        disc = Discretizer(DiscretizerSpec.from_dict(raw, where))
        actions_raw = raw.get("actions")
        if not isinstance(actions_raw, Mapping):
            raise spec_error(where, "actions", "missing [actions] table with names = [...]")
        actions = ActionMap.from_dict(actions_raw, where)
        augment = raw.get("augment", {})
        if not isinstance(augment, Mapping):
            raise spec_error(where, "augment", "must be a table")
        return cls(disc, actions, dict(augment), where)

    def to_dict(self) -> dict[str, Any]:
        """The whole spec as a dict."""
        out = self.discretizer.to_dict()
        out["actions"] = self.actions.to_dict()
        if self.augment:
            out["augment"] = dict(self.augment)
        return out


def load_spec(path_or_preset: str | Path) -> SpecBundle:
    """Load a spec TOML file, or a preset when the argument is one of :data:`PRESETS`."""
    if str(path_or_preset) in PRESETS and not Path(path_or_preset).exists():
        return load_preset(str(path_or_preset))
    return SpecBundle.from_dict(_read_toml(path_or_preset), str(path_or_preset))


def load_preset(name: str) -> SpecBundle:
    """One of :data:`PRESETS` (``gridworld-25``, ``dock-forward``, ``dock-backward``).

    >>> load_preset("dock-forward").discretizer.n_states
    1960
    """
    if name not in PRESETS:
        msg = f"preset: {name!r}: unknown (presets: {list(PRESETS)})"
        raise SpecError(msg)
    resource = resources.files("dockrl.datasets").joinpath("presets", f"{name}.toml")
    raw = tomllib.loads(resource.read_text(encoding="utf-8"))
    return SpecBundle.from_dict(raw, f"preset {name}")

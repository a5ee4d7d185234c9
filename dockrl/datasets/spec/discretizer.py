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

import bisect
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dockrl.datasets.spec.action_map import ActionMap, spec_error
from dockrl.datasets.spec.schema import (
    OUT_OF_RANGE_POLICIES,
    AbsentFlag,
    DiscretizerSpec,
    VariableSpec,
    read_toml,
)
from dockrl.errors import SpecError

__all__ = [
    "OUT_OF_RANGE_POLICIES",
    "PRESETS",
    "AbsentFlag",
    "ActionMap",
    "Discretizer",
    "DiscretizerSpec",
    "SpecBundle",
    "VariableSpec",
    "load_preset",
    "load_spec",
]

#: Names of the built-in presets (``dockrl/datasets/presets/<name>.toml``).
PRESETS = ("gridworld-25", "dock-forward", "dock-backward")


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
        #: per variable (inner edges, outer low, outer high, last bin) for digitize_one
        self._scalar = [
            ([float(e) for e in v.edges[1:-1]], float(v.edges[0]), float(v.edges[-1]), v.n_bins - 1)
            for v in spec.variables
        ]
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

    def digitize_one(self, state: Sequence[float] | NDArray[np.float64]) -> tuple[int, ...]:
        """:meth:`digitize` of one state ``(n,)``, as a tuple of bins.

        In-range values take a pure-Python path (a control loop acts on one
        state at a time, where numpy's per-call cost dominates); NaN and
        out-of-range values go through :meth:`digitize` (same result, same errors).

        >>> d = Discretizer.from_dict({"variables": [
        ...     {"name": "a", "range": [0, 1], "bins": 4, "absent": True}]})
        >>> d.digitize_one([0.3]), d.digitize_one([1.0]), d.digitize_one([float("nan")])
        ((1,), (3,), (4,))
        """
        values = state.tolist() if isinstance(state, np.ndarray) else list(state)
        if len(values) == len(self._scalar):
            out = []
            for (inner, lo, hi, last), x in zip(self._scalar, values, strict=True):
                v = float(x)
                if not lo <= v <= hi:  # NaN or out of range: the array path
                    break
                out.append(min(bisect.bisect_right(inner, v), last))
            else:
                return tuple(out)
        bins = self.digitize(np.asarray(state, dtype=np.float64).reshape(-1))
        return tuple(int(b) for b in bins)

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
    return SpecBundle.from_dict(read_toml(path_or_preset), str(path_or_preset))


def load_preset(name: str) -> SpecBundle:
    """One of :data:`PRESETS` (``gridworld-25``, ``dock-forward``, ``dock-backward``).

    >>> load_preset("dock-forward").discretizer.n_states
    2475
    """
    if name not in PRESETS:
        msg = f"preset: {name!r}: unknown (presets: {list(PRESETS)})"
        raise SpecError(msg)
    resource = resources.files("dockrl.datasets.spec").joinpath("presets", f"{name}.toml")
    raw = tomllib.loads(resource.read_text(encoding="utf-8"))
    return SpecBundle.from_dict(raw, f"preset {name}")

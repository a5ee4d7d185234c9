"""Action maps: action names <-> indices, aliases, continuous-command prototypes.

The discrete actions of a spec's ``[actions]`` table. Datasets store actions
as int64[1] indices (names in ``info.json``), as labels, or as continuous
command vectors that map to the nearest prototype. Re-exported by
:mod:`dockrl.datasets.spec.discretizer`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dockrl.errors import SpecError


def spec_error(where: str, field_name: str, what: str) -> SpecError:
    """The :class:`SpecError` ``"{where}: {field}: {what}"``."""
    return SpecError(f"{where}: {field_name}: {what}")


def finite_float(value: Any, where: str, field_name: str) -> float:
    """``value`` as a finite float, else a :class:`SpecError` naming the field."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise spec_error(where, field_name, f"must be a number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise spec_error(
            where, field_name, f"must be finite (infinite bounds cannot be binned), got {value!r}"
        )
    return out


@dataclass(frozen=True)
class ActionMap:
    """Action names <-> indices; optional aliases and continuous-command prototypes.

    >>> am = ActionMap(("F", "B", "L", "R", "TL", "TR"), aliases={"forward": "F"})
    >>> am.indices(["L", "forward", "TR"]).tolist()
    [2, 0, 5]
    >>> protos = {"F": (1.0, 0.0), "L": (0.0, 1.0)}
    >>> ActionMap(("F", "L"), prototypes=protos).nearest([[0.9, 0.2]]).tolist()
    [0]
    """

    names: tuple[str, ...]
    aliases: Mapping[str, str] = field(default_factory=dict)
    prototypes: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    feature: str = "action"

    def __post_init__(self) -> None:
        where = "actions"
        if not self.names or len(set(self.names)) != len(self.names):
            raise spec_error(where, "names", f"must be unique, got {list(self.names)}")
        for alias, target in self.aliases.items():
            if target not in self.names:
                raise spec_error(where, f"aliases.{alias}", f"{target!r} is not an action name")
        dims = {len(v) for v in self.prototypes.values()}
        if len(dims) > 1:
            raise spec_error(where, "prototypes", "all prototypes need the same length")
        for name in self.prototypes:
            if name not in self.names:
                raise spec_error(where, f"prototypes.{name}", "is not an action name")

    @property
    def n_actions(self) -> int:
        """Number of actions."""
        return len(self.names)

    def index(self, label: str) -> int:
        """Index of one action name or alias."""
        name = self.aliases.get(label, label)
        try:
            return self.names.index(name)
        except ValueError as err:
            msg = f"actions: {label!r}: not in the action map {list(self.names)}"
            raise SpecError(msg) from err

    def indices(self, labels: Sequence[str] | NDArray[Any]) -> NDArray[np.int64]:
        """Indices of a sequence of action names or aliases."""
        return np.array([self.index(str(label)) for label in labels], dtype=np.int64)

    def from_dataset_indices(
        self, values: ArrayLike, dataset_names: Sequence[str] | None, where: str = "action"
    ) -> NDArray[np.int64]:
        """Map a dataset's integer actions to this map's indices.

        When ``dataset_names`` lists every action (length > 1), values index
        it and are mapped by name; otherwise (None or one component name like
        ``["action_index"]``) values are taken as this map's indices.

        >>> ActionMap(("F", "B")).from_dataset_indices([0, 1, 1], ["B", "F"]).tolist()
        [1, 0, 0]
        """
        vals = np.asarray(values).reshape(-1)
        if vals.size and not np.all(np.equal(np.mod(vals, 1), 0)):
            msg = f"{where}: actions must be integers, got {vals[:3].tolist()}"
            raise SpecError(msg)
        ints = vals.astype(np.int64)
        if dataset_names is not None and len(dataset_names) > 1:
            table = self.indices(list(dataset_names))
            if ints.size and (ints.min() < 0 or ints.max() >= len(table)):
                msg = (
                    f"{where}: action index {int(ints.max())} outside the dataset's"
                    f" names {list(dataset_names)}"
                )
                raise SpecError(msg)
            return table[ints]
        if ints.size and (ints.min() < 0 or ints.max() >= self.n_actions):
            bad = int(ints.min()) if ints.min() < 0 else int(ints.max())
            msg = f"{where}: action index {bad} outside the action map {list(self.names)}"
            raise SpecError(msg)
        return ints

    def nearest(self, commands: ArrayLike) -> NDArray[np.int64]:
        """Index of the nearest prototype (Euclidean) of each command vector ``(..., k)``."""
        if not self.prototypes:
            msg = "actions: prototypes: none configured for continuous commands"
            raise SpecError(msg)
        names = list(self.prototypes)
        protos = np.array([self.prototypes[n] for n in names], dtype=np.float64)
        cmd = np.asarray(commands, dtype=np.float64)
        if cmd.ndim == 0 or cmd.shape[-1] != protos.shape[1]:
            msg = (
                f"actions: prototypes: commands need {protos.shape[1]} components,"
                f" got shape {cmd.shape}"
            )
            raise SpecError(msg)
        dist = np.sum((cmd[..., None, :] - protos) ** 2, axis=-1)
        order = np.array([self.names.index(n) for n in names], dtype=np.int64)
        return np.asarray(order[np.argmin(dist, axis=-1)], dtype=np.int64)

    def swap_table(self, pairs: Sequence[Sequence[str]], where: str = "swap") -> NDArray[np.int64]:
        """Permutation of indices exchanging each pair of names (e.g. L<->R).

        >>> ActionMap(("F", "L", "R")).swap_table([["L", "R"]]).tolist()
        [0, 2, 1]
        """
        table = np.arange(self.n_actions, dtype=np.int64)
        for pair in pairs:
            if len(pair) != 2:
                msg = f"{where}: {list(pair)}: needs exactly two action names"
                raise SpecError(msg)
            a, b = (self._checked(p, where) for p in pair)
            table[a], table[b] = b, a
        return table

    def _checked(self, name: str, where: str) -> int:
        if name not in self.names:
            msg = f"{where}: {name!r}: not in the action map {list(self.names)}"
            raise SpecError(msg)
        return self.names.index(name)

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any], where: str = "<spec>") -> ActionMap:
        """Validate an ``[actions]`` table: names; optional aliases, prototypes, feature."""
        names = raw.get("names")
        if (
            not isinstance(names, Sequence)
            or isinstance(names, str)
            or not all(isinstance(n, str) for n in names)
        ):
            raise spec_error(where, "actions.names", "must be a list of strings")
        aliases = raw.get("aliases", {})
        prototypes = raw.get("prototypes", {})
        if not isinstance(aliases, Mapping) or not all(
            isinstance(v, str) for v in aliases.values()
        ):
            raise spec_error(where, "actions.aliases", "must map labels to action names")
        if not isinstance(prototypes, Mapping):
            raise spec_error(where, "actions.prototypes", "must map action names to vectors")
        protos = {
            str(k): tuple(finite_float(x, where, f"actions.prototypes.{k}") for x in v)
            for k, v in prototypes.items()
        }
        feature = raw.get("feature", "action")
        if not isinstance(feature, str):
            raise spec_error(where, "actions.feature", "must be a string")
        try:
            return cls(tuple(names), dict(aliases), protos, feature)
        except SpecError as err:
            raise SpecError(f"{where}: {err}") from err

    def to_dict(self) -> dict[str, Any]:
        """Plain dict; ``from_dict(to_dict())`` rebuilds the map."""
        out: dict[str, Any] = {"names": list(self.names), "feature": self.feature}
        if self.aliases:
            out["aliases"] = dict(self.aliases)
        if self.prototypes:
            out["prototypes"] = {k: list(v) for k, v in self.prototypes.items()}
        return out

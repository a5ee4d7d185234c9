"""A discretization spec bound to a dataset: where each variable and the action live.

:func:`bind_spec` checks a spec (:class:`~dockrl.datasets.spec.discretizer.SpecBundle`)
against a dataset's features — every feature, component and action name must
exist, else :class:`~dockrl.errors.SpecError` naming the spec file and field —
and :func:`states_of` / :func:`actions_of` read an episode's continuous states
and action indices through the binding. A spec's ``actions.feature = "action"`` reads
the label from ``action_index`` when the dataset has it (layout 3, where ``action``
is the command vector); an ``absent_flag`` column may be missing from a layout-2
dataset, whose NaN values mark absence themselves, and ``observation.state_present``
from any dataset (ingest writes it only for a state with ``allow_nan``).
Shared by the discretize, augment and coverage stages (which is why it is its
own module: coverage and discretize both need it, and discretize writes
coverage reports).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.layout import (
    ACTION,
    ACTION_INDEX,
    STATE_PRESENT,
    absent_columns_missing_ok,
    action_index_feature,
    command_table,
)
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.spec.discretizer import Discretizer, SpecBundle
from dockrl.errors import NotDiscretizedError, SpecError


@dataclass(frozen=True)
class Binding:
    """A spec bound to a dataset's features: where each variable and the action live."""

    bundle: SpecBundle
    columns: tuple[tuple[str, int], ...]  # per variable: (feature, component position)
    flags: tuple[tuple[int, str, int, float], ...]  # (variable, feature, position, absent_when)
    action_feature: str
    action_mode: str  # "index" | "prototype"
    dataset_action_names: tuple[str, ...] | None
    #: per dataset label (``dataset_action_names`` order) the command vector of the
    #: ``action`` column, when the label is read from ``action_index`` and the
    #: sidecar has ``action_commands`` (layout 3)
    action_commands: NDArray[np.float32] | None = None

    @property
    def discretizer(self) -> Discretizer:
        """The spec's discretizer."""
        return self.bundle.discretizer


def _component(
    info_features: Mapping[str, Feature], feature: str, component: str | None, where: str
) -> int:
    feat = info_features.get(feature)
    if feat is None or feat.is_visual:
        known = sorted(k for k, f in info_features.items() if not f.is_visual)
        msg = f"{where}.feature: {feature!r} is not a numeric feature of the dataset ({known})"
        raise SpecError(msg)
    if component is None:
        if feat.shape[0] != 1:
            msg = f"{where}.component: needed, {feature!r} has {feat.shape[0]} components"
            raise SpecError(msg)
        return 0
    names = list(feat.names or [])
    if component not in names:
        msg = f"{where}.component: {component!r} is not a component of {feature!r} ({names})"
        raise SpecError(msg)
    return names.index(component)


def bind_spec(bundle: SpecBundle, reader: DatasetReader) -> Binding:
    """Check ``bundle`` against the dataset of ``reader``; SpecError names the field."""
    feats = reader.info.features
    src = f"{bundle.source} (dataset {reader.root})"
    columns = []
    flags = []
    for j, var in enumerate(bundle.discretizer.variables):
        where = f"{src}: variables[{j}]"
        columns.append((var.feature, _component(feats, var.feature, var.component, where)))
        if var.absent_flag is not None:
            flag = var.absent_flag
            if flag.feature not in feats and (
                flag.feature == STATE_PRESENT or absent_columns_missing_ok(reader.sidecar.layout)
            ):
                continue  # no presence column: the dataset has no absent values but NaN
            pos = _component(feats, flag.feature, flag.component, f"{where}.absent_flag")
            flags.append((j, flag.feature, pos, flag.absent_when))
    actions = bundle.actions
    action_feature = actions.feature
    if action_feature == ACTION:
        action_feature = action_index_feature(feats)
    feat = feats.get(action_feature)
    if feat is None:
        msg = f"{src}: actions.feature: {actions.feature!r} is not a feature of the dataset"
        raise SpecError(msg)
    names = tuple(feat.names) if feat.names else None
    if np.dtype(feat.dtype).kind in "iub":
        mode = "index"
        if names is not None and len(names) > 1:
            missing = [n for n in names if n not in actions.names and n not in actions.aliases]
            if missing:
                msg = (
                    f"{src}: actions.names: dataset action {missing[0]!r} is missing from the"
                    f" action map {list(actions.names)}"
                )
                raise SpecError(msg)
    else:
        mode = "prototype"
        if not actions.prototypes:
            msg = (
                f"{src}: actions.prototypes: {actions.feature!r} holds continuous commands"
                f" ({feat.dtype}); configure a prototype per action"
            )
            raise SpecError(msg)
        dim = len(next(iter(actions.prototypes.values())))
        if dim != feat.shape[0]:
            msg = (
                f"{src}: actions.prototypes: length {dim} but {actions.feature!r}"
                f" has {feat.shape[0]} components"
            )
            raise SpecError(msg)
    commands = None
    if action_feature == ACTION_INDEX and names is not None:
        commands = command_table(reader.sidecar.action_commands, names)
    return Binding(bundle, tuple(columns), tuple(flags), action_feature, mode, names, commands)


def states_of(frames: Mapping[str, NDArray[Any]], binding: Binding) -> NDArray[np.float64]:
    """Continuous states ``(T, n)`` of an episode (NaN where an absent flag says so)."""
    cols = [np.asarray(frames[f], dtype=np.float64)[:, pos] for f, pos in binding.columns]
    states = np.stack(cols, axis=-1) if cols else np.zeros((0, 0))
    for j, feature, pos, when in binding.flags:
        flag = np.asarray(frames[feature], dtype=np.float64)[:, pos]
        states[flag == when, j] = np.nan
    return states


def actions_of(
    frames: Mapping[str, NDArray[Any]], binding: Binding, where: str
) -> NDArray[np.int64]:
    """Action indices ``(T,)`` in the spec's action map."""
    values = np.asarray(frames[binding.action_feature])
    actions = binding.bundle.actions
    if binding.action_mode == "prototype":
        return actions.nearest(values.astype(np.float64))
    return actions.from_dataset_indices(values, binding.dataset_action_names, where)


#: The columns ``discretize`` adds.
DISCRETE_COLUMNS = ("observation.state_bins", "observation.state_index", "action_index")


def require_discretized(
    reader: DatasetReader, columns: tuple[str, ...] = DISCRETE_COLUMNS, hint: str = ""
) -> SpecBundle:
    """The stored spec of a discretized dataset, else :class:`NotDiscretizedError`
    (the one error of every stage that needs one) naming the dataset and what is missing.
    ``hint`` is added to the advice (e.g. ``"or pass a spec"``)."""
    advice = "run discretize first" + (f", {hint}" if hint else "")
    stored = reader.sidecar.spec
    if stored is None:
        msg = (
            f"{reader.root}: meta/dockrl.json: spec: missing, dataset is not discretized ({advice})"
        )
        raise NotDiscretizedError(msg)
    missing = [c for c in columns if c not in reader.info.features]
    if missing:
        msg = f"{reader.root}: {missing[0]}: column missing, dataset is not discretized ({advice})"
        raise NotDiscretizedError(msg)
    return stored

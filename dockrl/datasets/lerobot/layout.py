"""The column layout dockrl writes, so that LeRobot's trainers can learn from it.

Layout 3 (sidecar version 3, issue 23; docs/datasets.md "Features"):

- ``action`` float32[k] — the command the robot executed: a vector action as
  mapped, a label action as the command its label stands for (the topic
  map's ``commands``; the label's one-hot vector without them).
- ``action_index`` int64[1] — the discrete label, names = the labels in
  ``info.json``. Every dockrl stage that needs the label reads it here.
- ``observation.state`` — finite: an absent component (NaN in the recording,
  ``allow_nan``) is written as :data:`ABSENT_FILL` and marked 0.0 in
  ``observation.state_present`` float32[n] (1.0 = present), which the
  discretizer reads through the spec's ``absent_flag``. A vector action with
  ``allow_nan`` gets ``action_present`` the same way.
- ``observation.environment_state`` — with no camera and the topic map's
  ``environment_state``: the same values as the (filled) state.

Layout 2 (datasets written before): ``action`` int64[1] the index, NaN for
absent values, no presence columns. Both load; :func:`action_index_feature`
and :func:`absent_columns_missing_ok` tell readers which one they hold.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from dockrl.datasets.lerobot.info import Feature

if TYPE_CHECKING:
    from dockrl.datasets.recordings.topic_map import TopicMap

#: The layout this dockrl writes (the sidecar's ``layout``).
LAYOUT = 3
#: The layout of a dataset whose sidecar predates ``layout`` (version 2 or older).
LEGACY_LAYOUT = 2

ACTION = "action"
ACTION_INDEX = "action_index"
ACTION_PRESENT = "action_present"
STATE = "observation.state"
STATE_PRESENT = "observation.state_present"
ENV_STATE = "observation.environment_state"

#: What an absent component is written as: a constant (not a statistic of the data,
#: which a streaming writer does not know yet) so LeRobot's normalisation stays
#: finite; 0.0 because every normaliser maps a constant input to a constant, and
#: the presence column, not the value, says the component is absent.
ABSENT_FILL = 0.0


def filled(values: NDArray[Any]) -> tuple[NDArray[Any], NDArray[np.float32]]:
    """``(values with NaN -> ABSENT_FILL, presence 1.0 / 0.0)``, same shape.

    >>> v, p = filled(np.array([1.5, np.nan], dtype=np.float32))
    >>> v.tolist(), p.tolist()
    ([1.5, 0.0], [1.0, 0.0])
    """
    arr = np.asarray(values)
    absent = np.isnan(arr)
    present = (~absent).astype(np.float32)
    if not absent.any():
        return arr, present
    out = arr.copy()
    out[absent] = ABSENT_FILL
    return out, present


def command_rows(table: Sequence[Sequence[float]] | NDArray[Any]) -> NDArray[np.float32]:
    """The label -> command table as a float32 array ``(n_labels, k)``."""
    return np.asarray(table, dtype=np.float32).reshape(len(table), -1)


def commands_of(
    index: NDArray[Any], table: Sequence[Sequence[float]] | NDArray[Any]
) -> NDArray[np.float32]:
    """The command vectors ``(T, k)`` of label indices ``(T,)`` or ``(T, 1)``.

    >>> commands_of(np.array([[1], [0]]), [[1.0, 0.0], [0.0, -1.0]]).tolist()
    [[0.0, -1.0], [1.0, 0.0]]
    """
    rows = command_rows(table)
    return np.asarray(rows[np.asarray(index, dtype=np.int64).reshape(-1)], dtype=np.float32)


def _is_int(feat: Feature | None) -> bool:
    return feat is not None and not feat.is_visual and np.dtype(feat.dtype).kind in "iu"


def action_index_feature(features: Mapping[str, Feature]) -> str:
    """The column holding the discrete action label: ``action`` when it is an
    integer (layout 2, user datasets of int actions: as before), else
    ``action_index`` when the dataset has it (layout 3), else ``action``."""
    if _is_int(features.get(ACTION)) or not _is_int(features.get(ACTION_INDEX)):
        return ACTION
    return ACTION_INDEX


def label_names(features: Mapping[str, Feature]) -> tuple[str, ...] | None:
    """The action labels in ``info.json`` (of :func:`action_index_feature`), if named."""
    feat = features.get(action_index_feature(features))
    if feat is None or not feat.names or not _is_int(feat):
        return None
    return tuple(feat.names)


def absent_columns_missing_ok(layout: int) -> bool:
    """Whether a spec's ``absent_flag`` column may be missing: layout 2 marks absence
    by NaN in the value itself (which the discretizer reads as absent)."""
    return layout < LAYOUT


def commands_metadata(
    labels: Sequence[str], names: Sequence[str], table: Sequence[Sequence[float]]
) -> dict[str, Any]:
    """The sidecar's ``action_commands``: component names and each label's command."""
    return {
        "names": list(names),
        "commands": {
            str(lab): [float(v) for v in row] for lab, row in zip(labels, table, strict=True)
        },
    }


def command_table(
    meta: Mapping[str, Any] | None, labels: Sequence[str]
) -> NDArray[np.float32] | None:
    """The sidecar's ``action_commands`` as rows in ``labels`` order (None when absent
    or when a label has no command)."""
    if not meta:
        return None
    commands = meta.get("commands")
    if not isinstance(commands, Mapping) or any(lab not in commands for lab in labels):
        return None
    return command_rows([commands[lab] for lab in labels])


def ingest_features(tmap: TopicMap) -> dict[str, Feature]:
    """The numeric features ``ingest`` writes for a topic map (cameras and the
    reward / done / success columns aside), in this layout."""
    act = tmap.action
    state_names = list(tmap.state.names)
    n = len(state_names)
    if tmap.layout < LAYOUT:  # layout 2: the index in `action`, NaN kept
        return {
            STATE: Feature(tmap.state.dtype, (n,), state_names),
            ACTION: Feature(act.dtype, (len(act.names),), list(act.names))
            if act.vector
            else Feature("int64", (1,), list(act.names)),
        }
    feats = {
        STATE: Feature(tmap.state.dtype, (n,), state_names),
        ACTION: Feature(
            act.dtype if act.vector else "float32",
            (len(act.vector_names),),
            list(act.vector_names),
        ),
    }
    if tmap.state.allow_nan:
        feats[STATE_PRESENT] = Feature("float32", (n,), state_names)
    if tmap.environment_state and not tmap.cameras:
        feats[ENV_STATE] = Feature(tmap.state.dtype, (n,), state_names)
    if act.vector and act.allow_nan:
        feats[ACTION_PRESENT] = Feature("float32", (len(act.names),), list(act.names))
    if not act.vector:
        feats[ACTION_INDEX] = Feature("int64", (1,), list(act.names))
    return feats


def ingest_values(
    state: NDArray[Any], action: NDArray[Any], tmap: TopicMap
) -> dict[str, NDArray[Any]]:
    """One frame's values of :func:`ingest_features` from the synced state and action
    (a label action: its index ``[i]``)."""
    if tmap.layout < LAYOUT:
        return {STATE: state, ACTION: action}
    out: dict[str, NDArray[Any]] = {}
    if tmap.state.allow_nan:
        state, out[STATE_PRESENT] = filled(state)
    out[STATE] = state
    if tmap.environment_state and not tmap.cameras:
        out[ENV_STATE] = state
    act = tmap.action
    if act.vector:
        if act.allow_nan:
            action, out[ACTION_PRESENT] = filled(action)
        out[ACTION] = action
    else:
        out[ACTION_INDEX] = action
        out[ACTION] = commands_of(action, act.command_table())[0]
    return out


def ingest_sidecar_fields(tmap: TopicMap) -> dict[str, Any]:
    """The sidecar fields of an ingested dataset that come from the action map:
    ``actions`` (labels) and ``action_commands`` (label action), or neither; ``layout``
    when it is not this one."""
    act = tmap.action
    if tmap.layout < LAYOUT:
        return {"actions": None if act.vector else tuple(act.names), "layout": tmap.layout}
    if act.vector:
        return {"actions": None, "action_commands": None}
    return {
        "actions": tuple(act.names),
        "action_commands": commands_metadata(act.names, act.vector_names, act.command_table()),
    }

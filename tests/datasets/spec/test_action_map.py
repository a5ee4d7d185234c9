"""Tests of dockrl.datasets.spec.action_map: labels, dataset indices, prototypes, swaps."""

from __future__ import annotations

import numpy as np
import pytest

from dockrl.datasets.spec.action_map import ActionMap, finite_float
from dockrl.errors import SpecError

DOCK = ("F", "B", "L", "R", "TL", "TR")


def test_labels_and_aliases_map_to_indices() -> None:
    am = ActionMap(DOCK, aliases={"left": "L"})
    assert am.indices(["F", "left", "TR", "B"]).tolist() == [0, 2, 5, 1]
    assert am.n_actions == 6


def test_unknown_label_raises() -> None:
    with pytest.raises(SpecError, match=r"actions: 'UP': not in the action map"):
        ActionMap(DOCK).indices(["F", "UP"])


def test_dataset_indices_by_name_and_identity() -> None:
    am = ActionMap(DOCK)
    # the dataset lists its own names in another order
    ds_names = ["TR", "TL", "R", "L", "B", "F"]
    assert am.from_dataset_indices(np.array([[0], [5], [3]]), ds_names).tolist() == [5, 0, 2]
    # one component name (lerobot style) -> values are our indices
    assert am.from_dataset_indices([4, 0], ["action_index"]).tolist() == [4, 0]
    assert am.from_dataset_indices([1], None).tolist() == [1]


def test_dataset_indices_out_of_range_or_unknown_names_raise() -> None:
    am = ActionMap(DOCK)
    with pytest.raises(SpecError, match=r"data\.parquet: action: action index 6 outside"):
        am.from_dataset_indices([6], None, "data.parquet: action")
    with pytest.raises(SpecError, match="'X': not in the action map"):
        am.from_dataset_indices([0], ["F", "X"])
    with pytest.raises(SpecError, match="actions must be integers"):
        am.from_dataset_indices([0.5], None)


def test_nearest_prototype() -> None:
    protos = {"F": (1.0, 0.0, 0.0), "B": (-1.0, 0.0, 0.0), "TL": (0.0, 0.0, 1.0)}
    am = ActionMap(("F", "B", "TL"), prototypes=protos)
    cmds = np.array([[0.8, 0.1, 0.0], [-0.3, 0.0, 0.1], [0.1, 0.0, 0.9]])
    assert am.nearest(cmds).tolist() == [0, 1, 2]
    with pytest.raises(SpecError, match="commands need 3 components"):
        am.nearest(np.zeros((2, 2)))
    with pytest.raises(SpecError, match="prototypes: none configured"):
        ActionMap(DOCK).nearest([[1.0]])


def test_swap_table_is_an_involution() -> None:
    am = ActionMap(DOCK)
    table = am.swap_table([["L", "R"], ["TL", "TR"]])
    assert table.tolist() == [0, 1, 3, 2, 5, 4]
    assert np.array_equal(table[table], np.arange(6))
    with pytest.raises(SpecError, match=r"mirror\.swap: 'X': not in the action map"):
        am.swap_table([["L", "X"]], "mirror.swap")
    with pytest.raises(SpecError, match="needs exactly two action names"):
        am.swap_table([["L", "R", "F"]])


def test_dict_round_trip_and_validation() -> None:
    am = ActionMap(DOCK, aliases={"fwd": "F"}, prototypes={"F": (1.0,), "B": (-1.0,)})
    assert ActionMap.from_dict(am.to_dict()) == am
    with pytest.raises(SpecError, match=r"s\.toml: actions\.names: must be a list of strings"):
        ActionMap.from_dict({"names": "F"}, "s.toml")
    with pytest.raises(SpecError, match=r"s\.toml: actions: names: must be unique"):
        ActionMap.from_dict({"names": ["F", "F"]}, "s.toml")
    with pytest.raises(SpecError, match=r"aliases\.go: 'Z' is not an action name"):
        ActionMap.from_dict({"names": ["F"], "aliases": {"go": "Z"}})
    with pytest.raises(SpecError, match=r"prototypes\.Q: is not an action name"):
        ActionMap.from_dict({"names": ["F"], "prototypes": {"Q": [1.0]}})
    with pytest.raises(SpecError, match="prototypes: all prototypes need the same length"):
        ActionMap(("F", "B"), prototypes={"F": (1.0,), "B": (1.0, 2.0)})


def test_finite_float() -> None:
    assert finite_float(3, "w", "f") == 3.0
    with pytest.raises(SpecError, match="w: f: must be a number"):
        finite_float("3", "w", "f")
    with pytest.raises(SpecError, match="w: f: must be finite"):
        finite_float(float("nan"), "w", "f")

"""The column layout (issue 23): commands, presence, the sidecar's layout and commands."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.layout import (
    ABSENT_FILL,
    LAYOUT,
    LEGACY_LAYOUT,
    action_index_feature,
    command_table,
    commands_metadata,
    commands_of,
    filled,
    label_names,
)
from dockrl.datasets.lerobot.sidecar import Sidecar, agreement_problem
from dockrl.errors import DatasetError


def test_filled_replaces_nan_and_marks_it_absent() -> None:
    values = np.array([[1.0, np.nan, 3.0], [np.nan, np.nan, np.nan]], dtype=np.float32)
    out, present = filled(values)
    assert np.isfinite(out).all() and out.dtype == np.float32
    assert out.tolist() == [[1.0, ABSENT_FILL, 3.0], [ABSENT_FILL] * 3]
    assert present.tolist() == [[1.0, 0.0, 1.0], [0.0, 0.0, 0.0]]
    assert np.isnan(values).sum() == 4  # the input is not modified
    same, ones = filled(np.array([2.0, 5.0]))
    assert same.tolist() == [2.0, 5.0] and ones.tolist() == [1.0, 1.0]


def test_commands_of_looks_up_each_label() -> None:
    table = [[0.025, 0.0, 0.0], [-0.025, 0.0, 0.0], [0.0, 0.0, 0.157]]
    out = commands_of(np.array([[2], [0], [1], [2]]), table)
    assert out.dtype == np.float32 and out.shape == (4, 3)
    assert out[:, 0].tolist() == pytest.approx([0.0, 0.025, -0.025, 0.0])
    assert out[:, 2].tolist() == pytest.approx([0.157, 0.0, 0.0, 0.157])


def test_the_label_column_is_action_index_when_there_is_one() -> None:
    new = {
        "action": Feature("float32", (3,), ["forward", "lateral", "turn"]),
        "action_index": Feature("int64", (1,), ["F", "B"]),
    }
    old = {"action": Feature("int64", (1,), ["F", "B"])}
    vector = {"action": Feature("float32", (2,), ["vx", "wz"])}
    both = {**old, "action_index": Feature("int64", (1,), ["B", "F"])}  # layout 2, discretized
    assert action_index_feature(both) == "action" and label_names(both) == ("F", "B")
    assert action_index_feature(new) == "action_index" and label_names(new) == ("F", "B")
    assert action_index_feature(old) == "action" and label_names(old) == ("F", "B")
    assert label_names(vector) is None


def test_command_table_follows_the_label_order() -> None:
    meta = commands_metadata(["F", "B"], ["forward"], [[1.0], [-1.0]])
    table = command_table(json.loads(json.dumps(meta)), ["B", "F"])
    assert table is not None and table.tolist() == [[-1.0], [1.0]]
    assert command_table(meta, ["F", "L"]) is None  # a label without a command
    assert command_table(None, ["F"]) is None


def test_a_version_2_sidecar_is_layout_2_and_a_new_one_layout_3() -> None:
    old = Sidecar.from_dict({"version": 2, "actions": ["F", "B"]})
    assert old.layout == LEGACY_LAYOUT and old.action_commands is None
    again = Sidecar.from_dict(old.to_dict())  # written back as version 3, layout kept
    assert again.to_dict()["version"] == 3 and again.layout == LEGACY_LAYOUT
    assert again.derive(episodes={}).layout == LEGACY_LAYOUT  # a derived dataset keeps it
    meta = commands_metadata(["F", "B"], ["forward"], [[1.0], [-1.0]])
    new = Sidecar(actions=("F", "B"), action_commands=meta)
    raw = json.loads(json.dumps(new.to_dict()))
    assert raw["layout"] == LAYOUT and raw["action_commands"]["commands"]["B"] == [-1.0]
    back = Sidecar.from_dict(raw)
    assert back.layout == LAYOUT and back.action_commands == meta


def test_bad_layout_fields_name_the_field() -> None:
    with pytest.raises(DatasetError, match=r"x\.json: layout: expected a positive integer"):
        Sidecar.from_dict({"version": 3, "layout": "3"}, "x.json")
    with pytest.raises(DatasetError, match=r"x\.json: action_commands: expected an object"):
        Sidecar.from_dict({"version": 3, "action_commands": {"names": []}}, "x.json")


def test_datasets_of_other_layouts_or_commands_do_not_merge() -> None:
    a = Sidecar(actions=("F", "B"))
    b = Sidecar(actions=("F", "B"), layout=LEGACY_LAYOUT)
    c = Sidecar(
        actions=("F", "B"), action_commands=commands_metadata(["F", "B"], ["f"], [[1], [2]])
    )
    assert agreement_problem(a, a) is None
    assert "layout: 2 differs" in str(agreement_problem(a, b))
    assert "action_commands: differs" in str(agreement_problem(a, c))


def test_a_user_mapped_nan_vector_action_is_filled_with_its_presence() -> None:
    import tomllib

    from dockrl.datasets.lerobot.layout import ingest_features, ingest_values
    from dockrl.datasets.recordings.topic_map import parse_topic_map
    from tests.mcap_builders import topic_map_toml

    raw = tomllib.loads(topic_map_toml(camera=False))
    raw["action"] = {"topic": "/cmd", "fields": ["vx", "wz"], "allow_nan": True}
    tmap = parse_topic_map(raw, "m.toml")
    feats = ingest_features(tmap)
    assert feats["action_present"].names == ["vx", "wz"] and "action_index" not in feats
    state = np.array([1.0, 2.0, 3.0], np.float32)
    out = ingest_values(state, np.array([0.5, np.nan], np.float32), tmap)
    assert out["action"].tolist() == [0.5, ABSENT_FILL] and out["action_present"].tolist() == [1, 0]
    assert set(out) == {"observation.state", "action", "action_present"}  # no NaN state column

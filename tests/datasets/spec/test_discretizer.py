"""Tests of dockrl.datasets.spec.discretizer: bins, flat index, centres, specs, presets."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dockrl.datasets.spec.discretizer import (
    PRESETS,
    Discretizer,
    DiscretizerSpec,
    SpecBundle,
    load_preset,
    load_spec,
)
from dockrl.errors import SpecError


def _var(**kw: Any) -> dict[str, Any]:
    base: dict[str, Any] = {"name": "a", "range": [0.0, 1.0], "bins": 4}
    base.update(kw)
    return base


def _disc(*variables: dict[str, Any]) -> Discretizer:
    return Discretizer.from_dict({"variables": list(variables)})


# --- presets: the paper's state counts ---------------------------------------
@pytest.mark.parametrize(
    ("name", "shape", "n_states", "names", "actions"),
    [
        ("gridworld-25", (25, 25), 625, ("x", "y"), ("UP", "DOWN", "LEFT", "RIGHT")),
        (
            "dock-backward",
            (11, 11, 15),
            1815,
            ("size_left", "size_right", "head_pan"),
            ("F", "B", "L", "R", "TL", "TR"),
        ),
        (  # the paper's 14 x 14 x 10 = 1960 plus one absent value per variable
            "dock-forward",
            (15, 15, 11),
            2475,
            ("d", "phi", "alpha"),
            ("F", "B", "L", "R", "TL", "TR"),
        ),
    ],
)
def test_presets_match_paper_counts(
    name: str,
    shape: tuple[int, ...],
    n_states: int,
    names: tuple[str, ...],
    actions: tuple[str, ...],
) -> None:
    bundle = load_preset(name)
    assert bundle.discretizer.shape == shape
    assert bundle.discretizer.n_states == n_states
    assert bundle.discretizer.names == names
    assert bundle.actions.names == actions
    assert bundle.spec.name == name


def test_backward_preset_steps_and_absent() -> None:
    disc = load_preset("dock-backward").discretizer
    size_edges, _, pan_edges = disc.edges
    assert np.allclose(np.diff(size_edges), 2.7)
    assert np.allclose(np.degrees(np.diff(pan_edges)), 50.0 / 15.0)
    assert math.isclose(math.degrees(pan_edges[0]), 70.0)
    assert math.isclose(math.degrees(pan_edges[-1]), 120.0)
    assert disc.absent_bin == (10, 10, None)
    bins, _ = disc.transform(np.array([np.nan, 20.0, math.radians(95.0)]))
    assert bins.tolist() == [10, 2, 7]


def test_forward_preset_ranges() -> None:
    disc = load_preset("dock-forward").discretizer
    d, phi, alpha = disc.variables
    assert (d.lo, d.hi, phi.lo, phi.hi, alpha.lo, alpha.hi) == (15.0, 45.0, -7.0, 7.0, -0.35, 0.35)
    assert (d.bins, phi.bins, alpha.bins) == (14, 14, 10)  # the paper's 1960 regular states
    # "marker not detected": the env observes (NaN, NaN, NaN), one more state
    assert disc.absent_bin == (14, 14, 10)
    bins, _ = disc.transform(np.full(3, np.nan))
    assert tuple(bins) == disc.absent_bin


def test_presets_carry_mirror_for_docking() -> None:
    assert load_preset("dock-forward").augment["mirror"]["negate"] == ["phi", "alpha"]
    assert load_preset("dock-forward").augment["mirror"]["swap"] == [["L", "R"], ["TL", "TR"]]
    # backward docking has no left-right symmetry (panel on the robot's left)
    assert "mirror" not in load_preset("dock-backward").augment
    assert "mirror" not in load_preset("gridworld-25").augment
    assert set(load_preset("dock-backward").augment["noise"]["sigma"]) == {
        "size_left",
        "size_right",
        "head_pan",
    }


def test_load_spec_accepts_preset_name_and_unknown_preset_fails() -> None:
    assert load_spec("dock-forward").discretizer == load_preset("dock-forward").discretizer
    with pytest.raises(SpecError, match="preset: 'nope': unknown"):
        load_preset("nope")


# --- transform / centres -----------------------------------------------------
def test_transform_shapes_and_row_major_index() -> None:
    disc = load_preset("dock-forward").discretizer
    states = np.array([[[15.0, -7.0, -0.35], [45.0, 7.0, 0.35]]] * 2)  # (2, 2, 3)
    bins, index = disc.transform(states)
    assert bins.shape == (2, 2, 3) and bins.dtype == np.int64
    assert index.shape == (2, 2) and index.dtype == np.int64
    assert bins[0, 0].tolist() == [0, 0, 0]
    assert bins[0, 1].tolist() == [13, 13, 9]
    # row-major over the (15, 15, 11) bins: (13 * 15 + 13) * 11 + 9 = 2297 (a column-major
    # index would be 13 + 13 * 15 + 9 * 225 = 2233)
    assert disc.shape == (15, 15, 11)
    assert index.tolist() == [[0, 2297], [0, 2297]]


def test_bin_edges_are_left_closed_and_last_bin_holds_hi() -> None:
    disc = _disc(_var(range=[0.0, 3.0], bins=[0.0, 1.0, 3.0]))
    bins, _ = disc.transform(np.array([[0.0], [0.999], [1.0], [3.0]]))
    assert bins[:, 0].tolist() == [0, 0, 1, 1]


def test_clip_policy_clamps_to_end_bins() -> None:
    disc = _disc(_var(out_of_range="clip"))
    bins, _ = disc.transform(np.array([[-5.0], [7.0]]))
    assert bins[:, 0].tolist() == [0, 3]


def test_error_policy_raises_naming_variable() -> None:
    disc = _disc(_var(name="alpha", out_of_range="error"))
    with pytest.raises(SpecError, match=r"alpha: value 2\.0 outside \[0\.0, 1\.0\]"):
        disc.transform(np.array([[0.5], [2.0]]))


def test_drop_policy_keep_mask_and_clipping_transform() -> None:
    disc = _disc(_var(name="a", out_of_range="drop"), _var(name="b", out_of_range="clip"))
    states = np.array([[0.5, 0.5], [1.5, 0.5], [0.5, 9.0], [np.nan, 0.5]])
    assert disc.keep_mask(states).tolist() == [True, False, True, False]
    bins, _ = disc.transform(states)
    assert bins[1].tolist() == [3, 2]


def test_nan_without_absent_value_is_an_error() -> None:
    disc = _disc(_var(name="d"))
    with pytest.raises(SpecError, match="d: NaN but the variable has no absent value"):
        disc.transform(np.array([np.nan]))


def test_absent_value_is_last_bin_and_centre_is_nan() -> None:
    disc = _disc(_var(absent=True))
    assert disc.shape == (5,) and disc.absent_bin == (4,)
    bins, index = disc.transform(np.array([[np.nan], [0.1]]))
    assert bins[:, 0].tolist() == [4, 0]
    assert index.tolist() == [4, 0]
    centres = disc.centers(bins)
    assert math.isnan(centres[0, 0]) and centres[1, 0] == pytest.approx(0.125)


def test_integer_grid_centres_are_the_integers() -> None:
    disc = Discretizer.integer_grid({"x": (0, 24), "y": (0, 24)})
    cells = np.stack(np.meshgrid(np.arange(25), np.arange(25), indexing="ij"), -1).reshape(-1, 2)
    bins, index = disc.transform(cells.astype(float))
    assert np.array_equal(bins, cells)
    assert np.array_equal(index, np.arange(625))
    assert np.array_equal(disc.centers(bins), cells.astype(float))
    preset = load_preset("gridworld-25").discretizer
    assert disc.to_dict()["variables"] == preset.to_dict()["variables"]
    with pytest.raises(SpecError, match=r"x: value 25\.0 outside \[-0\.5, 24\.5\]"):
        disc.transform(np.array([25.0, 0.0]))
    # within half a cell of the border rounds to the border cell
    assert disc.transform(np.array([-0.4, 24.45]))[0].tolist() == [0, 24]


def test_unravel_inverts_ravel() -> None:
    disc = load_preset("dock-backward").discretizer
    idx = np.arange(disc.n_states)
    assert np.array_equal(disc.ravel(disc.unravel(idx)), idx)
    with pytest.raises(SpecError, match="index: outside"):
        disc.unravel(disc.n_states)


def test_bad_state_shapes_and_bins_raise() -> None:
    disc = load_preset("dock-forward").discretizer
    with pytest.raises(SpecError, match="last axis must have 3 values"):
        disc.transform(np.zeros((4, 2)))
    with pytest.raises(SpecError, match="d outside"):
        disc.centers(np.array([15, 0, 0]))
    with pytest.raises(SpecError, match="bins: outside shape"):
        disc.ravel(np.array([0, 0, 11]))


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_round_trip_bins_centres_bins(data: st.DataObject) -> None:
    name = data.draw(st.sampled_from(PRESETS))
    disc = load_preset(name).discretizer
    bins = np.array([data.draw(st.integers(0, n - 1)) for n in disc.shape], dtype=np.int64)
    again, index = disc.transform(disc.centers(bins))
    assert np.array_equal(again, bins)
    assert int(index) == int(np.ravel_multi_index(tuple(bins), disc.shape))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-100.0, 100.0), min_size=3, max_size=3))
def test_clipped_transform_bins_are_in_shape(values: list[float]) -> None:
    disc = load_preset("dock-forward").discretizer
    bins, index = disc.transform(np.array(values))
    assert np.all((bins >= 0) & (bins < np.array(disc.shape)))
    assert 0 <= int(index) < disc.n_states


# --- spec round trip and validation -------------------------------------------
@pytest.mark.parametrize("name", PRESETS)
def test_to_dict_from_dict_round_trip_through_json(name: str) -> None:
    bundle = load_preset(name)
    raw = json.loads(json.dumps(bundle.to_dict()))
    again = SpecBundle.from_dict(raw)
    assert again.discretizer == bundle.discretizer
    assert again.discretizer.to_dict() == bundle.discretizer.to_dict()
    assert again.actions == bundle.actions
    assert Discretizer.from_dict(bundle.discretizer.to_dict()) == bundle.discretizer


def test_from_toml_file(tmp_path: Path) -> None:
    path = tmp_path / "spec.toml"
    path.write_text(
        '[[variables]]\nname = "u"\nfeature = "observation.state"\ncomponent = "d"\n'
        "range = [0, 10]\nbins = [0, 2, 10]\n"
        '[actions]\nnames = ["A", "B"]\n',
        encoding="utf-8",
    )
    spec = DiscretizerSpec.from_toml(path)
    assert spec.variables[0].component == "d"
    assert spec.variables[0].edges == (0.0, 2.0, 10.0)
    assert load_spec(path).actions.names == ("A", "B")


def test_bad_spec_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('[[variables]]\nname = "d"\nrange = [0, 1]\nbins = -2\n', encoding="utf-8")
    with pytest.raises(SpecError, match=r"bad\.toml: variables\[0\]: bins: needs at least 1 bin"):
        load_spec(path)
    path.write_text("[[variables]\n", encoding="utf-8")
    with pytest.raises(SpecError, match=r"bad\.toml: not valid TOML"):
        load_spec(path)
    with pytest.raises(SpecError, match=r"missing\.toml: no such spec file"):
        load_spec(tmp_path / "missing.toml")


def test_spec_without_actions_or_variables_or_with_duplicates_fails() -> None:
    with pytest.raises(SpecError, match=r"s\.toml: actions: missing"):
        SpecBundle.from_dict({"variables": [_var()]}, "s.toml")
    with pytest.raises(SpecError, match="variables: must be a non-empty list"):
        DiscretizerSpec.from_dict({"variables": []})
    with pytest.raises(SpecError, match="duplicate variable name 'a'"):
        DiscretizerSpec.from_dict({"variables": [_var(), _var()]})


def test_absent_flag_round_trips() -> None:
    flag = {"feature": "observation.detected", "component": "left", "absent_when": 0.0}
    disc = _disc(_var(absent=True, absent_flag=flag))
    assert disc.variables[0].absent_flag is not None
    assert disc.to_dict()["variables"][0]["absent_flag"] == flag
    assert Discretizer.from_dict(disc.to_dict()) == disc


def test_variable_index() -> None:
    disc = load_preset("dock-forward").discretizer
    assert disc.variable_index("alpha") == 2
    with pytest.raises(SpecError, match="'beta': not a variable"):
        disc.variable_index("beta")


def test_gymnasium_spaces_contain_transform_output() -> None:
    disc = load_preset("dock-backward").discretizer
    bins, index = disc.transform(np.array([np.nan, 20.0, 1.5]))
    assert disc.space().contains(bins)
    assert disc.space(flat=True).contains(int(index))
    assert disc.space().nvec.tolist() == [11, 11, 15]

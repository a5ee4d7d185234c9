"""Tests of dockrl.datasets.spec.schema: validating variables and spec files."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from dockrl.datasets.spec.schema import (
    AbsentFlag,
    DiscretizerSpec,
    VariableSpec,
    read_toml,
)
from dockrl.errors import SpecError


def _var(**kw: Any) -> dict[str, Any]:
    base: dict[str, Any] = {"name": "a", "range": [0.0, 1.0], "bins": 4}
    base.update(kw)
    return base


def test_variable_sizes_count_the_absent_value() -> None:
    plain = VariableSpec.from_dict(_var())
    absent = VariableSpec.from_dict(_var(absent=True))
    grid = VariableSpec.from_dict({"name": "x", "range": [0, 24], "integer": True})
    assert (plain.n_bins, plain.size) == (4, 4)
    assert (absent.n_bins, absent.size) == (4, 5)
    assert (grid.n_bins, grid.size) == (25, 25)
    assert plain.edges == (0.0, 0.25, 0.5, 0.75, 1.0)


def test_variable_to_dict_from_dict_round_trip() -> None:
    flag = {"feature": "observation.detected", "component": "left", "absent_when": 0.0}
    var = VariableSpec.from_dict(_var(absent=True, absent_flag=flag, out_of_range="drop"))
    assert var.absent_flag == AbsentFlag("observation.detected", "left", 0.0)
    assert VariableSpec.from_dict(var.to_dict()) == var


def test_spec_from_toml_and_read_toml_errors(tmp_path: Path) -> None:
    path = tmp_path / "spec.toml"
    path.write_text('name = "s"\n[[variables]]\nname = "u"\nrange = [0, 10]\nbins = 5\n')
    spec = DiscretizerSpec.from_toml(path)
    assert spec.name == "s"
    assert [v.name for v in spec.variables] == ["u"]
    assert DiscretizerSpec.from_dict(spec.to_dict()) == spec
    path.write_text("[[variables]\n")
    with pytest.raises(SpecError, match=r"spec\.toml: not valid TOML"):
        read_toml(path)
    with pytest.raises(SpecError, match=r"gone\.toml: no such spec file"):
        read_toml(tmp_path / "gone.toml")


@pytest.mark.parametrize(
    ("variable", "match"),
    [
        (_var(range=[1.0, 1.0]), r"variables\[0\]: range: needs lo < hi"),
        (_var(range=[2.0, 1.0]), r"range: needs lo < hi"),
        (_var(range=[0.0, math.inf]), r"range: must be finite"),
        (_var(bins=0), r"bins: needs at least 1 bin"),
        (_var(bins=[0.0, 0.5, 0.5, 1.0]), r"bins: edges must be strictly increasing"),
        (_var(bins=[0.0, 0.5]), r"bins: edges span \[0\.0, 0\.5\] but range is"),
        (_var(bins=[1.0]), r"bins: explicit edges need at least 2"),
        (_var(bins="x"), r"bins: must be a count or a list"),
        (_var(bins=None), r"bins: missing"),
        (_var(out_of_range="wrap"), r"out_of_range: 'wrap' not in"),
        (_var(name=""), r"name: must be a non-empty string"),
        (_var(colour="red"), r"colour: unknown key"),
        (_var(integer=True), r"bins: integer variables get one bin per integer"),
        (
            {"name": "x", "range": [0.5, 3.0], "integer": True},
            r"range: an integer variable needs integer bounds",
        ),
        (_var(absent_flag={"feature": "f"}), r"absent_flag: needs absent = true"),
        (_var(component=3), r"component: must be a non-empty string"),
    ],
)
def test_bad_variable_specs_raise(variable: dict[str, Any], match: str) -> None:
    with pytest.raises(SpecError, match=match):
        DiscretizerSpec.from_dict({"variables": [variable]}, "spec.toml")

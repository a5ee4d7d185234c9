"""Tests of dockrl.pipeline.stages.coverage: the coverage stage on discretized and raw datasets."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from dockrl.datasets.spec.discretizer import load_preset
from dockrl.errors import NotDiscretizedError, OutputExistsError
from dockrl.pipeline.stages.coverage import coverage_report, dataset_state_indices
from dockrl.pipeline.stages.discretize import discretize_dataset
from tests.pipeline.stages.discretize_support import forward_dataset, ramp


@pytest.mark.slow
def test_coverage_of_discretized_and_raw_agree(tmp_path: Path) -> None:
    states = [ramp(6), ramp(6), ramp(3, 2)]  # episode 1 repeats episode 0's cells
    src = forward_dataset(tmp_path / "raw", states, images=False)
    discretize_dataset(src, tmp_path / "disc", "dock-forward", coverage=False)
    a = coverage_report(tmp_path / "disc", tmp_path / "cov-a")
    b = coverage_report(src, tmp_path / "cov-b", "dock-forward")
    # d runs 44 -> 31.5 in 2.5 cm steps over bins 15/7 cm wide: 6 cells an episode;
    # episode 1 repeats them, episode 2 starts phi 1 degree higher (1.0, 0.6, 0.2 against
    # 0, -0.4, -0.8: other phi bins), so its 3 cells are new: 6 + 3 = 9
    expected = 9
    for report in (a, b):
        data = json.loads(report.json_path.read_text())
        assert data["cells_visited"] == expected
        assert data["n_frames"] == 15
        # 15 x 15 x 11 = 2475 cells in the dock-forward preset
        assert (data["n_states"], data["fraction_visited"]) == (2475, round(9 / 2475, 6))
        assert sum(data["per_variable"]["d"]) == 15
        assert report.png_path.read_bytes()[:4] == b"\x89PNG"
    assert a.summary["dataset"] == str(tmp_path / "disc")


def test_raw_coverage_skips_dropped_frames(tmp_path: Path) -> None:
    src = forward_dataset(tmp_path / "raw", [ramp(14)], images=False)
    raw = load_preset("dock-forward").to_dict()
    raw["variables"][0]["out_of_range"] = "drop"
    from dockrl.datasets.spec.discretizer import SpecBundle

    index, _ = dataset_state_indices(src, SpecBundle.from_dict(raw))
    assert len(index) == 12


def test_raw_dataset_without_spec_fails(tmp_path: Path) -> None:
    src = forward_dataset(tmp_path / "raw", [ramp(2)], images=False)
    with pytest.raises(
        NotDiscretizedError,
        match=r"raw: meta/dockrl\.json: spec: missing, dataset is not discretized \(run "
        r"discretize first, or pass a spec\)",
    ):
        coverage_report(src, tmp_path / "cov")
    assert not (tmp_path / "cov").exists()


def test_existing_report_refused_unless_overwrite(tmp_path: Path) -> None:
    src = forward_dataset(tmp_path / "raw", [ramp(4)], images=False)
    (tmp_path / "cov").mkdir()
    (tmp_path / "cov" / "coverage.json").write_text("{}")
    with pytest.raises(OutputExistsError, match=r"cov: already exists \(pass overwrite=True"):
        coverage_report(src, tmp_path / "cov", "dock-forward")
    assert (tmp_path / "cov" / "coverage.json").read_text() == "{}"
    coverage_report(src, tmp_path / "cov", "dock-forward", overwrite=True)
    assert json.loads((tmp_path / "cov" / "coverage.json").read_text())["n_frames"] == 4
    # discretize's report beside its output (<out>.coverage) follows the same rule
    (tmp_path / "disc.coverage").mkdir()
    (tmp_path / "disc.coverage" / "x").write_text("x")
    with pytest.raises(OutputExistsError, match=r"disc.coverage: already exists"):
        discretize_dataset(src, tmp_path / "disc", "dock-forward")
    assert not (tmp_path / "disc").exists()

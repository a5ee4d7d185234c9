"""`dockrl sweep`: grid cells, identical results on any executor, cached cells, outputs."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from dockrl.cli import app
from dockrl.errors import ConfigError
from dockrl.experiments.sweep import cell_key, load_sweep, parse_sweep, run_sweep, summarize
from dockrl.experiments.sweep_cells import Cell, run_cell
from dockrl.progress import ProgressEvent

TINY = """
[sweep]
experiment = "docking"
out = "out"
seeds = [0, 1]
workers = 1

[params]
env = "dock-forward"
demos = 2
episodes = 6
trials = 10

[grid]
sigma = [0.5, 1.5]
"""


def _spec(tmp_path: Path, text: str = TINY, name: str = "sweep.toml"):
    path = tmp_path / name
    path.write_text(text)
    return load_sweep(path)


def test_cells_cover_the_grid_once_per_seed_with_the_fixed_params(tmp_path):
    spec = _spec(
        tmp_path,
        TINY.replace(
            "sigma = [0.5, 1.5]", 'sigma = [0.5, 1.5]\nactivation = ["single", "gaussian"]'
        ),
    )
    cells = spec.cells()
    assert len(cells) == 2 * 2 * 2
    assert {(c.params["sigma"], c.params["activation"], c.seed) for c in cells} == {
        (s, a, seed) for s in (0.5, 1.5) for a in ("single", "gaussian") for seed in (0, 1)
    }
    assert all(c.params["episodes"] == 6 and c.params["env"] == "dock-forward" for c in cells)
    assert spec.out == (tmp_path / "out").resolve()
    assert len({cell_key(c) for c in cells}) == len(cells)


@pytest.mark.slow
def test_results_are_identical_on_any_executor_and_cells_are_cached(tmp_path):
    (tmp_path / "a").mkdir()
    one = run_sweep(_spec(tmp_path / "a"))
    assert one.ran == 4 and one.cached == 0
    (tmp_path / "b").mkdir()
    two = run_sweep(_spec(tmp_path / "b"), workers=2)
    assert two.rows == one.rows  # a pool of 2 gives the same table as in-process
    # the metrics are a function of the cell alone, in any order
    cell = Cell("docking", {**one.spec.params, "sigma": 1.5}, 1)
    assert run_cell(cell) == {k: v for k, v in one.rows[3].items() if k not in ("sigma", "seed")}
    # a re-run costs nothing; a lost or half-written cell is run again
    again = run_sweep(one.spec)
    assert (again.ran, again.cached) == (0, 4) and again.rows == one.rows
    cells = sorted((one.spec.out / "cells").glob("*.json"))
    assert len(cells) == 4
    cells[0].unlink()
    cells[1].write_text('{"metrics": ')
    events: list[ProgressEvent] = []
    resumed = run_sweep(one.spec, progress=events.append)
    assert (resumed.ran, resumed.cached) == (2, 2) and resumed.rows == one.rows
    assert events[0].message == "4 cells: 2 cached, 2 to run"
    counted = [(e.stage, e.unit, e.done, e.total) for e in events if e.counted]
    assert counted == [("sweep", "cells", d, 4) for d in (0, 2, 3, 4)]  # cached count as done


@pytest.mark.skipif(
    os.environ.get("DOCKRL_REQUIRE_INTEROP") != "1"
    and __import__("importlib").util.find_spec("ray") is None,
    reason="ray not installed (CI requires it)",
)
@pytest.mark.slow
def test_ray_gives_the_same_table_as_the_local_pool(tmp_path, ray_session):
    text = TINY.replace("seeds = [0, 1]", "seeds = [0]").replace(
        "sigma = [0.5, 1.5]", "sigma = [1.0]"
    )
    (tmp_path / "l").mkdir()
    (tmp_path / "r").mkdir()
    local = run_sweep(_spec(tmp_path / "l", text))
    ray = run_sweep(_spec(tmp_path / "r", text), executor="ray", workers=1)
    assert ray.rows == local.rows


@pytest.mark.slow
def test_outputs_table_csv_summary_and_one_plot_per_swept_parameter(tmp_path):
    text = TINY.replace("sigma = [0.5, 1.5]", 'sigma = [0.5]\nactivation = ["single", "gaussian"]')
    res = run_sweep(_spec(tmp_path, text))
    data = json.loads(res.files["json"].read_text())
    assert data["grid"] == {"sigma": [0.5], "activation": ["single", "gaussian"]}
    assert len(data["rows"]) == 4 and {"success", "false_positive", "aborted"} <= set(
        data["rows"][0]
    )
    for r in data["rows"]:
        assert r["success"] + r["false_positive"] + r["aborted"] == pytest.approx(1.0)
    csv_lines = res.files["csv"].read_text().splitlines()
    assert csv_lines[0].startswith("sigma,activation,seed,success") and len(csv_lines) == 5
    points = json.loads(res.files["summary"].read_text())["points"]
    assert [p["activation"] for p in points] == ["single", "gaussian"]
    gauss = [r["success"] for r in data["rows"] if r["activation"] == "gaussian"]
    assert points[1]["success"] == pytest.approx(sum(gauss) / 2) and points[1]["seeds"] == 2
    # the 95 % t interval over the two seeds, computed here by hand (t(1) = 12.706)
    half = 12.706 * float(np.std(gauss, ddof=1)) / math.sqrt(2)
    assert points[1]["success.ci95"] == pytest.approx(
        [sum(gauss) / 2 - half, sum(gauss) / 2 + half]
    )
    for param in ("sigma", "activation"):
        assert res.files[f"plot-{param}"].read_bytes()[:4] == b"\x89PNG"


def test_summary_leaves_out_missing_metrics_and_counts_them():
    spec = parse_sweep(
        {"sweep": {"experiment": "refine", "out": "o", "seeds": [0, 1]}, "grid": {"k": [1]}},
        Path("s.toml"),
    )
    rows = [
        {"k": 1, "seed": 0, "t.demos_to_target": 10},
        {"k": 1, "seed": 1, "t.demos_to_target": None},
    ]
    (point,) = summarize(spec, rows)
    assert point["t.demos_to_target"] == 10 and point["t.demos_to_target.n"] == 1


OK = {"experiment": "docking", "out": "o"}


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({}, r"sweep: missing table \[sweep\]"),
        ({"sweep": {"experiment": "x", "out": "o"}}, r"sweep.experiment: 'x': expected one of"),
        ({"sweep": {"experiment": "docking"}}, r"sweep.out: expected the output directory"),
        ({"sweep": {**OK, "seeds": []}}, r"sweep.seeds: expected"),
        (
            {"sweep": {**OK, "seeds": [1, 1]}},
            r"sweep.seeds: \[1, 1\]: a seed is listed twice",
        ),
        (
            {"sweep": {**OK, "workers": 0}},
            r"sweep.workers: expected an integer >= 1",
        ),
        (
            {"sweep": {**OK, "executor": "slurm"}},
            r"sweep.executor: 'slurm'",
        ),
        ({"sweep": {**OK, "colour": 1}}, r"sweep.colour: unknown"),
        ({"sweep": OK, "axes": {}}, r"axes: unknown table"),
        (
            {"sweep": OK, "grid": {"sigma": []}},
            r"grid.sigma: expected a non-empty list",
        ),
        (
            {
                "sweep": OK,
                "params": {"sigma": 1},
                "grid": {"sigma": [1]},
            },
            r"grid.sigma: also given in \[params\]",
        ),
    ],
)
def test_bad_sweep_files_name_the_file_and_key(data, message):
    with pytest.raises(ConfigError, match=r"^s.toml: " + message):
        parse_sweep(data, Path("s.toml"))


def test_unknown_cell_parameters_and_files_are_errors_and_the_cli_prints_one_line(tmp_path):
    with pytest.raises(ConfigError, match=r"sweep: docking: sigmaa: unknown parameter"):
        run_cell(Cell("docking", {"sigmaa": 1.0}, 0))
    with pytest.raises(ConfigError, match=r"^sweep: docking: marker_spacing: must be >= 0.045"):
        run_cell(Cell("docking", {"marker_spacing": 0.01}, 0))
    with pytest.raises(ConfigError, match=r"^sweep: docking: marker_size: expected a number"):
        run_cell(Cell("docking", {"marker_size": "big"}, 0))
    with pytest.raises(ConfigError, match=r"^sweep: docking: test_perception: expected analytic"):
        run_cell(Cell("docking", {"test_perception": "lidar"}, 0))
    with pytest.raises(ConfigError, match=r"nope.toml: no such sweep file"):
        load_sweep(tmp_path / "nope.toml")
    with pytest.raises(
        ConfigError, match=r"sweep.toml: cannot read the sweep file: Is a directory"
    ):
        (tmp_path / "dir" / "sweep.toml").mkdir(parents=True)
        load_sweep(tmp_path / "dir" / "sweep.toml")
    with pytest.raises(ConfigError, match=r"bad.toml/x: cannot read the sweep file"):
        (tmp_path / "bad.toml").write_text("")
        load_sweep(tmp_path / "bad.toml" / "x")  # a path through a file
    bad = tmp_path / "bad.toml"
    bad.write_text("[sweep\n")
    res = CliRunner().invoke(app, ["sweep", str(bad)])
    assert res.exit_code != 0 and "bad.toml: not valid TOML" in str(res.exception)


def test_a_docking_cell_runs_demonstrations_and_tests_at_its_station(monkeypatch):
    import dockrl.evaluation.rollouts as rollouts
    import dockrl.pipeline.stages.teleop as teleop

    seen = {}
    record, evaluate = teleop.record_demonstrations, rollouts.evaluate_policy

    def spy_record(*args, **kwargs):
        seen["teleop"] = args[2].geometry  # record_demonstrations(env, out, options)
        return record(*args, **kwargs)

    def spy_evaluate(*args, **kwargs):
        seen["test"] = dict(kwargs.get("env_kwargs") or {})
        return evaluate(*args, **kwargs)

    monkeypatch.setattr(teleop, "record_demonstrations", spy_record)
    monkeypatch.setattr(rollouts, "evaluate_policy", spy_evaluate)
    params = {"demos": 1, "trials": 2, "episodes": 2, "marker_spacing": 0.09}
    out = run_cell(Cell("docking", params, 0))
    want = {"marker_size": 0.03, "marker_spacing": 0.09, "marker_offset_y": 0.0}
    assert seen == {"teleop": want, "test": {"perception": "analytic", **want}}
    assert out["episodes"] == 2
    run_cell(Cell("docking", {"demos": 1, "trials": 2, "episodes": 2}, 0))
    assert seen == {"teleop": None, "test": {"perception": "analytic"}}  # default: as before

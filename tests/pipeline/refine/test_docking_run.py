"""``run_refine``, the docking run's front door: what it refuses before any work."""

from __future__ import annotations

import pytest

from dockrl.errors import OutputExistsError, PipelineError
from dockrl.pipeline.refine.docking_run import run_refine
from dockrl.pipeline.refine.loop import RefineConfig
from dockrl.pipeline.refine.options import RefineOptions

DOCK = RefineOptions(env="dock-forward")


def test_run_refine_checks_out_dir_before_any_work(tmp_path):
    out, hub = tmp_path / "out", tmp_path / "hub"
    (out / "base").mkdir(parents=True)
    (out / "base" / "x").write_text("data")
    with pytest.raises(OutputExistsError, match=r"out: already exists and is not a refine run"):
        run_refine(out / "base", out, RefineConfig(), DOCK, hub=hub)
    with pytest.raises(PipelineError, match=r"out: overwrite=True would delete the dataset"):
        run_refine(out / "base", out, RefineConfig(), DOCK, hub=hub, overwrite=True)
    with pytest.raises(PipelineError, match=r"out: overwrite=True would delete the hub"):
        run_refine(tmp_path / "ds", out, RefineConfig(), DOCK, hub=out, overwrite=True)
    with pytest.raises(PipelineError, match=r"recordings and overwrite=True: give one of them"):
        run_refine(out, out, RefineConfig(), DOCK, recordings=[out], overwrite=True)
    assert (out / "base" / "x").read_text() == "data" and not (hub / "repos").exists()

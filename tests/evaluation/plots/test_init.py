"""Plots leave the caller's matplotlib alone."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SCRIPT = """
import matplotlib
matplotlib.use("svg")  # what a user's program chose
import numpy as np
import dockrl.evaluation.plots.receptive_field as rf
import dockrl.evaluation.plots.refine, dockrl.evaluation.plots.sweep
import dockrl.evaluation.plots.coverage, dockrl.evaluation.plots.trajectory
import dockrl.pipeline.stages.train, dockrl.experiments.sweep
fig = rf.plot_receptive_fields(np.ones((2, 4)), (2, 2), 0, out=OUT)
import matplotlib.pyplot as plt
print(matplotlib.get_backend(), len(plt.get_fignums()), type(fig).__name__)
"""


def test_importing_and_plotting_keeps_the_backend_and_opens_no_pyplot_figure(
    tmp_path: Path,
) -> None:
    out = tmp_path / "field.png"
    run = subprocess.run(
        [sys.executable, "-c", SCRIPT.replace("OUT", repr(str(out)))],
        capture_output=True,
        text=True,
        check=True,
    )
    assert run.stdout.split() == ["svg", "0", "Figure"]
    assert out.read_bytes().startswith(b"\x89PNG")

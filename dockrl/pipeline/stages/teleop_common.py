"""What both tele-operation stages share: the report, the files' names, the seeds.

:mod:`dockrl.pipeline.stages.teleop` (the docking tasks) and
:mod:`dockrl.pipeline.stages.teleop_task` (task files) both import from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dockrl.errors import OutputExistsError, PipelineError
from dockrl.evaluation.rollouts import child_sequence
from dockrl.io.outputs import refuse_overlap

#: Simulated time between two action commands (s); the dataset's fps is its inverse.
STEP_PERIOD_S = 0.5

TOPIC_MAP = "topic_map.toml"
REPORT = "teleop_report.json"


@dataclass
class TeleopReport:
    """Summary of a ``teleop-sim`` run (also written as ``teleop_report.json``)."""

    env: str
    output: Path  # the directory of MCAP files
    attempts: int
    files: list[Path] = field(default_factory=list)
    outcomes: dict[str, int] = field(default_factory=dict)
    steps_kept: list[int] = field(default_factory=list)
    suboptimal_actions: int = 0
    episodes: list[dict[str, Any]] = field(default_factory=list)

    @property
    def kept(self) -> int:
        return len(self.files)

    @property
    def discarded(self) -> int:
        return self.attempts - self.kept

    @property
    def topic_map(self) -> Path:
        return self.output / TOPIC_MAP

    @property
    def summary(self) -> dict[str, Any]:
        """``teleop_report.json`` without the per-episode and per-file lists."""
        return {k: v for k, v in self.to_dict().items() if k not in ("episodes", "files")}

    def to_dict(self) -> dict[str, Any]:
        steps = np.asarray(self.steps_kept, dtype=np.float64)
        return {
            "env": self.env,
            "attempts": self.attempts,
            "kept": self.kept,
            "discarded": self.discarded,
            "outcomes": self.outcomes,
            "mean_steps_kept": float(steps.mean()) if steps.size else math.nan,
            "std_steps_kept": float(steps.std(ddof=1)) if steps.size > 1 else math.nan,
            "suboptimal_actions": self.suboptimal_actions,
            "topic_map": self.topic_map.name,
            "files": [p.name for p in self.files],
            "episodes": self.episodes,
        }


def attempt_seed(root: np.random.SeedSequence, i: int) -> int:
    """The env seed of attempt ``i`` (the i-th child of ``root``, as ``root.spawn``).

    >>> root = np.random.SeedSequence(5)
    >>> attempt_seed(root, 1) == int(root.spawn(2)[1].generate_state(1)[0])
    True
    """
    return int(child_sequence(root, i).generate_state(1)[0])


def prepare_output(out: Path, overwrite: bool) -> None:
    """Make the recordings directory; its MCAP files are refused, or with ``overwrite``
    deleted (never in /, home or around the cwd: :func:`refuse_overlap`)."""
    if overwrite:
        refuse_overlap(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        stale = sorted(out.glob("*.mcap"))
        if stale and not overwrite:
            msg = (
                f"{out}: already holds {len(stale)} MCAP files (e.g. {stale[0].name}); "
                "pass overwrite=True / --overwrite to replace them"
            )
            raise OutputExistsError(msg)
        for old in stale:
            old.unlink()
    except OSError as err:
        msg = f"{out}: cannot prepare output directory: {err.strerror}"
        raise PipelineError(msg) from err

"""What both tele-operation stages share: the options, the report, the files' names, the seeds.

:mod:`dockrl.pipeline.stages.teleop` (the docking tasks) and
:mod:`dockrl.pipeline.stages.teleop_task` (task files) both import from here.
:class:`TeleopOptions` is checked once, on construction (``PipelineError``
``teleop-sim: FIELD: ...``); the stages and the CLI only build it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dockrl.errors import EvaluationError, OutputExistsError, PipelineError
from dockrl.evaluation.envs.docking.robot import Pose
from dockrl.evaluation.envs.docking.teleop import END_MODES
from dockrl.evaluation.rollouts import child_sequence
from dockrl.evaluation.tasks.registry import PERCEPTIONS
from dockrl.io.outputs import refuse_overlap

#: Simulated time between two action commands (s); the dataset's fps is its inverse.
STEP_PERIOD_S = 0.5

TOPIC_MAP = "topic_map.toml"
REPORT = "teleop_report.json"


def _fail(name: str, text: str) -> PipelineError:
    return PipelineError(f"teleop-sim: {name}: {text}")


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True)
class TeleopOptions:
    """The ``teleop-sim`` options (one place for their defaults and checks).

    ``n_episodes``: demonstrations to attempt (None with ``starts``: one per
    start); ``starts``: start poses ``(x, y, yaw)`` (m, m, rad), cycled; a
    discarded attempt from a start is redone (new seed) up to
    ``tries_per_start`` attempts in all (not with ``keep_failed`` or
    ``until_kept``); ``until_kept``: attempt until ``n_episodes`` are kept (at
    most ``3 n + 10`` attempts); ``suboptimal_prob``: operator noise;
    ``end_on``: ``perception`` (the robot's goal test) or ``operator`` (the
    true pose docked); ``overwrite``: delete the ``.mcap`` files already in the
    output; ``start_metadata``: one dict per start, added to its recordings'
    ``dockrl.teleop`` metadata; ``geometry``: the station's marker geometry,
    the docking envs' ``marker_size`` / ``marker_spacing`` / ``marker_offset_y``
    (m; given, it is recorded in every recording's metadata). ``perception``,
    ``starts``, ``end_on`` and ``geometry`` are the docking tasks' only.

    >>> TeleopOptions(n_episodes=3).episodes, TeleopOptions(starts=[(0.4, 0, 3.1)]).episodes
    (3, 1)
    >>> TeleopOptions(n_episodes=0)
    Traceback (most recent call last):
    ...
    dockrl.errors.PipelineError: teleop-sim: n_episodes: must be >= 1, got 0
    """

    n_episodes: int | None = None
    seed: int | None = 0
    perception: str = "analytic"
    starts: Sequence[Pose] | None = None
    suboptimal_prob: float = 0.1
    keep_failed: bool = False
    max_steps: int = 80
    until_kept: bool = False
    end_on: str = "perception"
    overwrite: bool = False
    tries_per_start: int = 3
    start_metadata: Sequence[dict[str, Any]] | None = None
    geometry: Mapping[str, float] | None = None

    def __post_init__(self) -> None:
        if self.perception not in PERCEPTIONS:
            known = ", ".join(PERCEPTIONS)
            raise _fail("perception", f"unknown mode {self.perception!r} (known: {known})")
        self._check_counts()
        if self.starts is not None:
            object.__setattr__(self, "starts", _poses(self.starts))
        if self.n_episodes is None and self.starts is None:
            raise _fail("n_episodes", "required without starts")
        p = self.suboptimal_prob
        if not (isinstance(p, int | float) and math.isfinite(p) and 0.0 <= p <= 1.0):
            raise _fail("suboptimal_prob", f"must be in [0, 1], got {p!r}")
        if self.end_on not in END_MODES:
            raise _fail("end_on", f"expected one of {', '.join(END_MODES)}, got {self.end_on!r}")
        if self.start_metadata is not None:
            object.__setattr__(self, "start_metadata", self._metadata(self.start_metadata))
        if self.geometry is not None:
            object.__setattr__(self, "geometry", _geometry(self.geometry))

    def _check_counts(self) -> None:
        n = self.n_episodes
        if n is not None and (not _is_int(n) or n < 1):
            raise _fail("n_episodes", f"must be >= 1, got {n!r}")
        if not _is_int(self.max_steps) or self.max_steps < 1:
            raise _fail("max_steps", f"must be an integer >= 1, got {self.max_steps!r}")
        if not _is_int(self.tries_per_start) or self.tries_per_start < 1:
            raise _fail("tries_per_start", f"must be an integer >= 1, got {self.tries_per_start!r}")
        if self.seed is not None and (not _is_int(self.seed) or self.seed < 0):
            raise _fail("seed", f"must be an integer >= 0 or None, got {self.seed!r}")

    def _metadata(self, items: Sequence[dict[str, Any]]) -> tuple[dict[str, Any], ...]:
        if self.starts is None or len(items) != len(self.starts):
            given = "no starts" if self.starts is None else f"{len(self.starts)} starts"
            raise _fail("start_metadata", f"needs one dict per start ({len(items)} for {given})")
        if not all(isinstance(m, dict) for m in items):
            raise _fail("start_metadata", "every item must be a dict")
        return tuple(items)

    @property
    def episodes(self) -> int:
        """The number of demonstrations asked for (``n_episodes``, else one per start)."""
        if self.n_episodes is not None:
            return self.n_episodes
        return len(self.starts or ())


def _geometry(values: Mapping[str, Any]) -> dict[str, float]:
    """``values`` checked as the docking envs' marker geometry (one-line errors)."""
    from dockrl.evaluation.envs.docking.scenario import GEOMETRY_KEYS, StationGeometry

    if not isinstance(values, Mapping):
        raise _fail("geometry", f"expected a table of {', '.join(GEOMETRY_KEYS)}")
    unknown = sorted(set(values) - set(GEOMETRY_KEYS))
    if unknown:
        raise _fail("geometry", f"{unknown[0]}: unknown key (known: {', '.join(GEOMETRY_KEYS)})")
    try:
        StationGeometry(**values)
    except EvaluationError as err:
        raise _fail("geometry", str(err)) from err
    return {k: float(v) for k, v in values.items()}


def _poses(starts: Sequence[Pose]) -> tuple[Pose, ...]:
    """``starts`` as a tuple of ``(x, y, yaw)`` floats; empty or malformed is an error."""
    if len(starts) == 0:
        raise _fail("starts", "no start poses")
    out = []
    for i, pose in enumerate(starts):
        try:
            x, y, yaw = (float(v) for v in pose)
        except (TypeError, ValueError) as err:
            raise _fail(f"starts[{i}]", f"expected 3 numbers (x, y, yaw), got {pose!r}") from err
        if not all(math.isfinite(v) for v in (x, y, yaw)):
            raise _fail(f"starts[{i}]", f"expected 3 finite numbers, got {pose!r}")
        out.append((x, y, yaw))
    return tuple(out)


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


def topic_map_head(
    robot_type: str, task_text: str, clock: str, state: str, names: Sequence[str]
) -> list[str]:
    """The lines every simulated recording's topic map opens with: fps, robot type,
    task, one episode per file, the clock topic and the ``[state]`` table (without
    its optional keys), one line each."""
    q = json.dumps
    return [
        f"fps = {round(1.0 / STEP_PERIOD_S)}",
        f"robot_type = {q(robot_type)}",
        f"task = {q(task_text)}",
        "environment_state = true  # no camera: observation.environment_state = the state",
        "",
        "[episodes]",
        'split = "file"',
        "",
        "[clock]",
        f"topic = {q(clock)}",
        "",
        "[state]",
        f"topic = {q(state)}",
        "fields = [" + ", ".join(q(n) for n in names) + "]",
        "max_age = 0.1",
    ]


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

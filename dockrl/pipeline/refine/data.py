"""Dataset plumbing of the refinement loop: merge, summarize, hub commits, start spaces.

- :func:`merge_datasets` appends the episodes of one dataset to another
  (same features) into a new dataset, carrying ``meta/dockrl.json``
  (discretizer, actions, per-episode provenance re-indexed).
- :func:`summarize_dataset` gives episodes, frames and state coverage.
- :class:`HubStore` commits each arm's revisions to a :class:`~dockrl.datasets.hub.store.Hub`
  (arm ``<arm>`` on branch ``refine-<arm>`` tagged ``<arm>-iteration-<k>``).
- :func:`start_workspace` / :func:`pose_to_start` / :func:`start_to_pose`
  describe docking start poses by the scenario's own start parameters
  (distance to the markers, direction seen from them, yaw offset from
  facing them), so a coarse grid over them is a grid over the region where
  episodes start, and uniform sampling matches the simulator's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.datasets.lerobot.sidecar import REFINE
from dockrl.errors import DatasetError, DockrlError, PipelineError
from dockrl.io.jsonio import write_json
from dockrl.pipeline.refine.failure_regions import Workspace
from dockrl.pipeline.refine.outcomes import DatasetSummary

_DEFAULTS = ("timestamp", "frame_index", "episode_index", "index", "task_index")


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def merge_datasets(
    base: Path | str,
    addition: Path | str,
    out: Path | str,
    provenance: dict[str, dict[str, Any]] | None = None,
) -> Path:
    """A new dataset at ``out``: the episodes of ``base`` then those of ``addition``.

    The features must agree (the addition was ingested and discretized like
    the base). The sidecar is :func:`~dockrl.datasets.lerobot.sidecar.merge_sidecars` of
    the two: the base's, with the addition's episode provenance appended under
    the new indices, ``origin = "refine"`` and, in ``extra``, ``refine`` =
    ``provenance[<recording file name>]`` (the refine loop's: strategy, arm,
    iteration, request, and for take-over the evaluation episode, step,
    reason, pose, perceived state), or ``{}`` when it has none. A recording
    the loop wrote itself (``provenance[...]["recording"]``) is stored as
    ``source_file`` relative to the refine output directory, which may have
    been renamed since it was written.
    """
    from dockrl.datasets.lerobot.reader import DatasetReader

    rb, ra = DatasetReader(base), DatasetReader(addition)
    fb = {k: f.to_dict() for k, f in rb.info.features.items() if k not in _DEFAULTS}
    fa = {k: f.to_dict() for k, f in ra.info.features.items() if k not in _DEFAULTS}
    for key in sorted(set(fb) | set(fa)):
        if fb.get(key, {}).get("dtype") != fa.get(key, {}).get("dtype") or fb.get(key, {}).get(
            "shape"
        ) != fa.get(key, {}).get("shape"):
            msg = f"{addition}: features.{key}: does not match the base dataset {base}"
            raise PipelineError(msg)
    from dockrl.datasets.lerobot.merge import merge_datasets as merge_stored

    # video segments reused as encoded, statistics exact (dockrl.datasets.lerobot.merge);
    # the addition's episodes get origin "refine" (dockrl.datasets.lerobot.sidecar)
    try:
        merge_stored([base, addition], out, origins=[None, REFINE])
    except DatasetError as err:
        raise PipelineError(str(err)) from err
    _annotate(Path(out), rb.num_episodes, provenance or {})
    return Path(out)


def _annotate(out: Path, n_base: int, provenance: dict[str, dict[str, Any]]) -> None:
    """Add the refine provenance of every added episode to ``out``'s sidecar (``extra``)."""
    from dockrl.datasets.lerobot.info import SIDECAR_PATH
    from dockrl.datasets.lerobot.reader import DatasetReader

    side = DatasetReader(out).sidecar
    episodes = dict(side.episodes)
    for i, prov in side.episodes.items():
        if i < n_base:
            continue
        refine = provenance.get(Path(prov.source_file or "").name, {})
        # a recording the loop wrote itself: relative to the refine output directory
        source = refine.get("recording", prov.source_file)
        episodes[i] = replace(prov, source_file=source, extra={**prov.extra, "refine": refine})
    write_json(out / SIDECAR_PATH, replace(side, episodes=episodes).to_dict())


def summarize_dataset(dataset: Path | str) -> DatasetSummary:
    """Episodes, frames and the fraction of discrete states visited (discretized datasets)."""
    from dockrl.datasets.lerobot.reader import DatasetReader
    from dockrl.evaluation.visits import coverage_counts, coverage_summary
    from dockrl.pipeline.stages.coverage import dataset_state_indices

    reader = DatasetReader(dataset)
    try:
        index, disc = dataset_state_indices(dataset)
        coverage = float(coverage_summary(coverage_counts(index, disc), disc)["fraction_visited"])
    except DockrlError:
        coverage = math.nan
    return DatasetSummary(reader.num_episodes, reader.num_frames, coverage)


@dataclass
class HubStore:
    """Commits refine revisions of each arm to a hub repo (see the module docstring)."""

    hub: Any
    repo: str
    tag_prefix: str = ""

    def commit(
        self, dataset: Path, arm: str, tag: str, parent: str | None, lineage: dict[str, Any]
    ) -> str:
        """Commit ``dataset`` as a child of ``parent``; returns ``org/name@<short id>``."""
        parents = [parent.partition("@")[2] or parent] if parent else None
        rev = self.hub.commit(
            self.repo,
            dataset,
            message=f"refine {arm} {tag}",
            branch=self.branch(arm),
            parents=parents,
            stage="refine",
            params=lineage.get("params"),
            inputs=[Path(p).name for p in lineage.get("inputs", [])],
            tags=[self.tag(arm, tag)],
        )
        return f"{rev.repo}@{rev.short}"

    def branch(self, arm: str, prefix: str | None = None) -> str:
        """The branch ``arm``'s revisions go on (with ``prefix``, default ``tag_prefix``)."""
        return f"{self.tag_prefix if prefix is None else prefix}refine-{arm}"

    def tag(self, arm: str, tag: str, prefix: str | None = None) -> str:
        """The hub tag of ``arm``'s revision ``tag`` (``iteration-<k>``)."""
        return f"{self.tag_prefix if prefix is None else prefix}{arm}-{tag}"

    def names_taken(self, arms: Sequence[str], prefix: str) -> list[str]:
        """The branches and tags of ``repo`` a run with ``prefix`` would write that exist."""
        branches, tags = self.hub.branches(self.repo), self.hub.tags(self.repo)
        taken = [
            f"branch {self.branch(a, prefix)}" for a in arms if self.branch(a, prefix) in branches
        ]
        taken += [
            f"tag {t}"
            for t in tags
            for a in arms
            if t.startswith(self.tag(a, "iteration-", prefix))
        ]
        return taken

    def claim_prefix(self, arms: Sequence[str]) -> str:
        """Give a new run names of its own: ``tag_prefix`` if no branch or tag of a run
        with it exists in ``repo``, else the first free ``<tag_prefix>run<k>-`` (k >= 2),
        so an earlier run on the same repo (``dockrl run`` re-running its refine stage,
        ``--overwrite``, another ``--out``) is never in the way. Sets and returns it."""
        prefix, k = self.tag_prefix, 1
        while self.names_taken(arms, prefix):
            k += 1
            prefix = f"{self.tag_prefix}run{k}-"
        self.tag_prefix = prefix
        return prefix

    def base(self, dataset: Path | str) -> tuple[Path, str]:
        """Resolve the base dataset (directory or hub ref) to (local dir, revision spec).

        A directory is committed to ``repo`` first (the head is reused when
        nothing changed); a ref of another repo is copied into ``repo``.
        """
        from dockrl.datasets.hub.store import resolve_dataset

        text = str(dataset)
        path = Path(text).expanduser()
        if path.is_dir():
            local = resolve_dataset(path, self.hub)
            rev = self.hub.commit(self.repo, local, message="refine base", stage="refine-base")
            return local, f"{rev.repo}@{rev.short}"
        rev = self.hub.resolve(text)
        local = self.hub.materialize(text)
        if rev.repo != self.repo:
            rev = self.hub.commit(self.repo, local, message=f"refine base from {rev.spec}")
        return Path(local), f"{rev.repo}@{rev.short}"


def start_workspace(scenario: Any) -> Workspace:
    """(distance m, direction rad, yaw offset rad) box of the scenario's random starts."""
    j = float(scenario.start_yaw_jitter)
    return Workspace(
        names=("distance", "direction", "yaw_offset"),
        low=(float(scenario.start_distance[0]), float(scenario.start_direction[0]), -j),
        high=(float(scenario.start_distance[1]), float(scenario.start_direction[1]), j),
    )


def _nominal_yaw(scenario: Any, direction: float) -> float:
    return float(scenario.nominal_yaw_at(direction))


def pose_to_start(scenario: Any, pose: Sequence[float]) -> tuple[float, float, float]:
    """A pose (x, y, yaw) as start parameters (distance, direction, yaw offset).

    >>> from dockrl.evaluation.envs.docking.scenario import FORWARD
    >>> [round(v, 6) for v in pose_to_start(FORWARD, (0.4, 0.0, math.pi - 0.1))]
    [0.4, 0.0, -0.1]
    """
    x, y, yaw = float(pose[0]), float(pose[1]), float(pose[2])
    direction = math.atan2(y, x)
    return (math.hypot(x, y), direction, _wrap(yaw - _nominal_yaw(scenario, direction)))


def start_to_pose(scenario: Any, start: Sequence[float]) -> tuple[float, float, float]:
    """Inverse of :func:`pose_to_start` (yaw wrapped to [-pi, pi)).

    >>> from dockrl.evaluation.envs.docking.scenario import BACKWARD
    >>> p = start_to_pose(BACKWARD, (0.4, 0.1, 0.05))
    >>> [round(v, 6) for v in pose_to_start(BACKWARD, p)]
    [0.4, 0.1, 0.05]
    """
    dist, direction, off = (float(v) for v in start)
    yaw = _wrap(_nominal_yaw(scenario, direction) + off)
    return (dist * math.cos(direction), dist * math.sin(direction), yaw)


def poses_to_starts(scenario: Any, poses: NDArray[np.floating]) -> NDArray[np.float64]:
    """Row-wise :func:`pose_to_start`, shape (n, 3)."""
    arr = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    rows = [pose_to_start(scenario, p.tolist()) for p in arr]
    return np.array(rows, dtype=np.float64).reshape(-1, 3)

"""The typed ``meta/dockrl.json`` sidecar: the one reader and writer of it.

lerobot ignores the file; dockrl keeps in it what a dataset needs beyond
LeRobot v3.0. Format version :data:`SIDECAR_VERSION` (3)::

    {
      "version": 3,
      "layout": 3,           # the column layout (dockrl.datasets.lerobot.layout):
                             #   3 = action vector + action_index, finite state +
                             #   *_present; 2 = action index in `action`, NaN state
      "action_commands": {"names": [...], "commands": {"F": [...], ...}},
                             # the command vector each label stands for (label
                             #   actions written as vectors); absent otherwise
      "spec": {...},         # the whole discretization spec (SpecBundle.to_dict():
                             #   variables, actions = action map, augment table);
                             #   discretized datasets only
      "actions": [...],      # action names, when there is no spec (ingested data)
      "topic_map": {...},    # the topic map the recordings were ingested with
      "task": {...},         # optional: the task the demonstrations came from (a task
                             #   file's name, content, env id / entry point, kwargs,
                             #   gymnasium / package versions; docs/tasks.md)
      "episodes": {"0": {...EpisodeProvenance...}, ...},
      "runs": {"ingest": {...}, "discretize": {...}, "augment": {...}, "merge": {...}},
                             # the summary of each stage that produced the data
      "lineage": {...},      # the hub revision record (written by the hub only)
      "files": {"data/chunk-000/file-000.parquet": {"size": N, "sha256": HEX}, ...},
                             # every data and video file as written (optional; the
                             #   writer records it, :mod:`~dockrl.datasets.lerobot.checksums`)
      ...                    # keys of other writers, carried through unchanged
    }

A version-2 file is migrated to ``layout = 2`` (its columns are the old ones;
a stage deriving a dataset from it keeps that layout). Files without
``version`` are version 1 (dockrl before issue #10: the spec split
into ``discretizer`` / ``actions`` / ``action_map`` / ``augment``, ``ingest`` =
``{topic_map, report}``, ``discretize`` / ``augment_run`` summaries, refine's
``refine: true``); :meth:`Sidecar.from_dict` migrates them on read, so old
datasets keep loading. A version newer than this dockrl raises
:class:`~dockrl.errors.DatasetVersionError`.

Read it as ``DatasetReader(root).sidecar`` (which completes a version-1 spec
with the ``action`` feature's names). Stages derive an output's sidecar from their input's with
:meth:`Sidecar.derive` (carries ``topic_map``, ``runs`` and other writers' keys,
drops ``lineage`` and ``files``: a derived dataset is not the input's revision and
its writer records its own files) and write it
with :meth:`Sidecar.to_dict`. :func:`merge_sidecars` concatenates the episode
provenance of datasets appended one after another.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from dockrl.datasets.lerobot.checksums import FileRecord, parse_records, records_to_dict
from dockrl.datasets.lerobot.info import SIDECAR_PATH
from dockrl.datasets.lerobot.layout import LAYOUT, LEGACY_LAYOUT
from dockrl.datasets.spec.discretizer import Discretizer, SpecBundle
from dockrl.errors import DatasetError, DatasetVersionError

SIDECAR_VERSION = 3

#: ``EpisodeProvenance.origin`` of an episode recorded as a demonstration.
RECORDING = "recording"
#: ``EpisodeProvenance.origin`` of an episode a refine iteration added.
REFINE = "refine"


@dataclass(frozen=True)
class EpisodeProvenance:
    """Where one episode came from (``episodes[str(index)]``), kept through every stage.

    - ``source_file`` — the recording (MCAP / bag) the episode was ingested
      from; set by ingest, never rewritten by a later stage (None for
      datasets not made by ingest) — except that refine stores a recording
      it wrote itself relative to its output directory (which the runner
      renames into place, so an absolute path would go stale).
    - ``file_episode`` — the episode's index within that recording.
    - ``source_dataset`` / ``source_episode`` — the *immediate input* dataset
      of the stage that wrote the episode (discretize, augment, merge: its
      path or hub ref as given) and the episode's index in it; with the
      revision's ``lineage.inputs`` they lead back one stage at a time.
    - ``transform`` — ``identity`` | ``mirror`` | ``noise`` | ``mirror+noise``
      (augment); ``params`` — the transform's parameters.
    - ``augmented`` — True for episodes made by augmentation (trainers may
      leave them out).
    - ``origin`` — :data:`RECORDING` or :data:`REFINE` (added by a refine
      iteration); later stages may add kinds.
    - ``extra`` — further per-episode fields of other writers, carried as is.
    """

    source_file: str | None = None
    file_episode: int | None = None
    source_episode: int | None = None
    source_dataset: str | None = None
    transform: str = "identity"
    params: Mapping[str, Any] = field(default_factory=dict)
    augmented: bool = False
    origin: str = RECORDING
    extra: Mapping[str, Any] = field(default_factory=dict)

    _KEYS = (
        "source_file",
        "file_episode",
        "source_episode",
        "source_dataset",
        "transform",
        "params",
        "augmented",
        "origin",
    )

    @classmethod
    def from_dict(cls, raw: Any, where: str, version: int = SIDECAR_VERSION) -> EpisodeProvenance:
        """Validate one entry; a version-1 ``refine: true`` becomes ``origin = "refine"``."""
        if not isinstance(raw, Mapping):
            msg = f"{where}: expected an object, got {type(raw).__name__}"
            raise DatasetError(msg)
        data = dict(raw)
        refine = data.pop("refine", False) if version < 2 else False
        if refine:
            data.setdefault("origin", REFINE)
        extra = {k: v for k, v in data.items() if k not in cls._KEYS}
        return cls(
            source_file=_opt(data, "source_file", str, where),
            file_episode=_opt_int(data, "file_episode", where),
            source_episode=_opt_int(data, "source_episode", where),
            source_dataset=_opt(data, "source_dataset", str, where),
            transform=_opt(data, "transform", str, where) or "identity",
            params=dict(_opt(data, "params", Mapping, where) or {}),
            augmented=bool(_opt(data, "augmented", bool, where) or False),
            origin=_opt(data, "origin", str, where) or RECORDING,
            extra=extra,
        )

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = dict(self.extra)
        out.update(
            source_file=self.source_file,
            file_episode=self.file_episode,
            source_episode=self.source_episode,
            source_dataset=self.source_dataset,
            transform=self.transform,
            params=dict(self.params),
            augmented=self.augmented,
            origin=self.origin,
        )
        return out

    def derived(
        self, source_episode: int, source_dataset: str | None = None, **changes: Any
    ) -> EpisodeProvenance:
        """This record for an episode made from it: episode ``source_episode`` of the
        input ``source_dataset`` (the recording fields are kept)."""
        return replace(
            self, source_episode=source_episode, source_dataset=source_dataset, **changes
        )


@dataclass(frozen=True)
class Sidecar:
    """``meta/dockrl.json`` of one dataset (see the module docstring)."""

    spec: SpecBundle | None = None
    actions: tuple[str, ...] | None = None
    topic_map: Mapping[str, Any] | None = None
    #: the task the demonstrations came from (``task_record_of``), carried by every stage
    task: Mapping[str, Any] | None = None
    episodes: Mapping[int, EpisodeProvenance] = field(default_factory=dict)
    runs: Mapping[str, Any] = field(default_factory=dict)
    lineage: Mapping[str, Any] | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)
    version: int = SIDECAR_VERSION
    layout: int = LAYOUT
    action_commands: Mapping[str, Any] | None = None
    #: relative path -> size and SHA-256 at write time (None: not recorded)
    files: Mapping[str, FileRecord] | None = None

    @property
    def action_names(self) -> tuple[str, ...] | None:
        """The action names: the spec's action map, else ``actions``."""
        if self.spec is not None:
            return tuple(self.spec.actions.names)
        return self.actions

    def provenance(self, episode: int) -> EpisodeProvenance:
        """The record of ``episode`` (a fresh one when the dataset has none)."""
        return self.episodes.get(episode) or EpisodeProvenance()

    def augmented_episodes(self) -> set[int]:
        """Indices of the episodes made by augmentation."""
        return {i for i, p in self.episodes.items() if p.augmented}

    def derive(
        self,
        *,
        spec: SpecBundle | None = None,
        episodes: Mapping[int, EpisodeProvenance],
        run: tuple[str, Mapping[str, Any]] | None = None,
    ) -> Sidecar:
        """The sidecar of a dataset a stage made from this one (no ``lineage``)."""
        runs = dict(self.runs)
        if run is not None:
            runs[run[0]] = dict(run[1])
        return replace(
            self,
            spec=spec if spec is not None else self.spec,
            episodes=dict(episodes),
            runs=runs,
            lineage=None,
            version=SIDECAR_VERSION,
            files=None,
        )

    # --- serialization --------------------------------------------------------------
    @classmethod
    def from_dict(
        cls,
        raw: Mapping[str, Any],
        where: str = SIDECAR_PATH,
        *,
        action_names: Sequence[str] | None = None,
    ) -> Sidecar:
        """Validate (and migrate a version-1) ``meta/dockrl.json`` content.

        ``action_names`` (the dataset's ``action`` feature names) complete a
        version-1 spec that stored a discretizer but no action names.
        """
        data = dict(raw)
        version = _version(data.pop("version", 1), where)
        if version == 1:
            data = _migrate_v1(data, action_names)
        layout = data.pop("layout", LEGACY_LAYOUT if version < 3 else LAYOUT)
        if isinstance(layout, bool) or not isinstance(layout, int) or layout < 1:
            msg = f"{where}: layout: expected a positive integer, got {layout!r}"
            raise DatasetError(msg)
        commands = data.pop("action_commands", None)
        if commands is not None and not (
            isinstance(commands, Mapping) and isinstance(commands.get("commands"), Mapping)
        ):
            msg = f"{where}: action_commands: expected an object with `commands`"
            raise DatasetError(msg)
        spec = _spec(data, where)
        actions = data.pop("actions", None)
        if actions is not None and (
            not isinstance(actions, list) or not all(isinstance(a, str) for a in actions)
        ):
            msg = f"{where}: actions: expected a list of action names"
            raise DatasetError(msg)
        topic_map = _object(data.pop("topic_map", None), where, "topic_map")
        task = _object(data.pop("task", None), where, "task")
        episodes = _episodes(data.pop("episodes", None) or {}, where, version)
        runs = _object(data.pop("runs", None) or {}, where, "runs", " (stage -> summary)")
        lineage = _object(data.pop("lineage", None), where, "lineage")
        raw_files = data.pop("files", None)
        files = None if raw_files is None else parse_records(raw_files, f"{where}: files")
        return cls(
            spec=spec,
            actions=tuple(actions) if actions is not None else None,
            topic_map=topic_map,
            task=task,
            episodes=episodes,
            runs=runs or {},
            lineage=lineage,
            extra=data,
            version=SIDECAR_VERSION,
            layout=layout,
            action_commands=dict(commands) if commands is not None else None,
            files=files,
        )

    def to_dict(self) -> dict[str, Any]:
        """The JSON content (current version; empty fields left out)."""
        out: dict[str, Any] = {"version": SIDECAR_VERSION, "layout": self.layout}
        if self.action_commands is not None:
            out["action_commands"] = dict(self.action_commands)
        if self.spec is not None:
            out["spec"] = self.spec.to_dict()
        elif self.actions is not None:
            out["actions"] = list(self.actions)
        if self.topic_map is not None:
            out["topic_map"] = dict(self.topic_map)
        if self.task is not None:
            out["task"] = dict(self.task)
        if self.episodes:
            out["episodes"] = {str(i): p.to_dict() for i, p in sorted(self.episodes.items())}
        if self.runs:
            out["runs"] = dict(self.runs)
        if self.lineage is not None:
            out["lineage"] = dict(self.lineage)
        if self.files is not None:
            out["files"] = records_to_dict(self.files)
        for key, value in self.extra.items():
            out.setdefault(key, value)
        return out


def stored_discretizer(raw: Mapping[str, Any], where: str = SIDECAR_PATH) -> Discretizer | None:
    """Only the discretizer of a sidecar's content (any version; no action names
    needed), e.g. for a state count; None when the dataset is not discretized.
    A malformed spec raises :class:`~dockrl.errors.SpecError` naming the field."""
    version = raw.get("version", 1)
    spec = raw.get("discretizer") if version == 1 else raw.get("spec")
    if spec is None:
        return None
    key = "discretizer" if version == 1 else "spec"
    if not isinstance(spec, Mapping):
        msg = f"{where}: {key}: expected an object"
        raise DatasetError(msg)
    return Discretizer.from_dict(spec, f"{where}: {key}")


def merge_sidecars(
    parts: Sequence[tuple[Sidecar, int]],
    *,
    labels: Sequence[str] | None = None,
    origins: Sequence[str | None] | None = None,
    summary: Mapping[str, Any] | None = None,
) -> Sidecar:
    """The sidecar of datasets appended in order: ``parts`` = ``(sidecar, n_episodes)``.

    Episode ``j`` of part ``k`` becomes episode ``sum(n of earlier parts) + j``,
    its provenance kept, with ``source_dataset = labels[k]``,
    ``source_episode = j`` and ``origin = origins[k]`` when that is not None.
    Spec, topic map and other keys come from the first part; every part must
    have the same spec and action names (else
    :class:`~dockrl.errors.DatasetError` naming the field). ``summary`` goes to
    ``runs["merge"]``.
    """
    if not parts:
        msg = "merge: parts: nothing to merge"
        raise DatasetError(msg)
    first = parts[0][0]
    episodes: dict[int, EpisodeProvenance] = {}
    offset = 0
    for k, (side, n) in enumerate(parts):
        name = labels[k] if labels is not None else f"parts[{k}]"
        problem = agreement_problem(first, side)
        if problem is not None:
            msg = f"{name}: meta/dockrl.json: {problem}"
            raise DatasetError(msg)
        origin = origins[k] if origins is not None else None
        for j in range(n):
            prov = side.provenance(j)
            changes: dict[str, Any] = {} if origin is None else {"origin": origin}
            label = labels[k] if labels is not None else None
            episodes[offset + j] = prov.derived(j, label, **changes)
        offset += n
    run = ("merge", dict(summary)) if summary is not None else None
    return first.derive(episodes=episodes, run=run)


def agreement_problem(first: Sidecar, other: Sidecar) -> str | None:
    """Why datasets with these sidecars cannot share episodes (their spec or action
    names differ: the discrete columns would mean different things), else None."""
    a = first.spec.to_dict() if first.spec is not None else None
    b = other.spec.to_dict() if other.spec is not None else None
    if a != b:
        return "spec: differs from the first dataset's"
    if first.layout != other.layout:
        return f"layout: {other.layout} differs from the first dataset's {first.layout}"
    if first.action_commands != other.action_commands:
        return "action_commands: differs from the first dataset's"
    if first.action_names != other.action_names:
        theirs, ours = list(other.action_names or []), list(first.action_names or [])
        return f"actions: differs from the first dataset's ({theirs} vs {ours})"
    return None


# --- helpers ------------------------------------------------------------------------
def _opt(data: Mapping[str, Any], key: str, kind: Any, where: str) -> Any:
    value = data.get(key)
    if value is not None and not isinstance(value, kind):
        msg = f"{where}.{key}: expected {getattr(kind, '__name__', kind)}, got {value!r}"
        raise DatasetError(msg)
    return value


def _opt_int(data: Mapping[str, Any], key: str, where: str) -> int | None:
    value = data.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int):
        msg = f"{where}.{key}: expected an integer, got {value!r}"
        raise DatasetError(msg)
    return value


def _version(version: Any, where: str) -> int:
    """The stored format version, checked (DatasetVersionError when newer than this dockrl)."""
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        msg = f"{where}: version: expected a positive integer, got {version!r}"
        raise DatasetError(msg)
    if version > SIDECAR_VERSION:
        msg = (
            f"{where}: version: {version} is newer than this dockrl reads"
            f" ({SIDECAR_VERSION}); upgrade dockrl"
        )
        raise DatasetVersionError(msg)
    return version


def _object(value: Any, where: str, key: str, what: str = "") -> dict[str, Any] | None:
    """``value`` (the sidecar's ``key``) as a dict, None when absent; else DatasetError."""
    if value is None:
        return None
    if not isinstance(value, Mapping):
        msg = f"{where}: {key}: expected an object{what}"
        raise DatasetError(msg)
    return dict(value)


def _spec(data: dict[str, Any], where: str) -> SpecBundle | None:
    """Pop and parse ``spec`` (None when absent or null; SpecError names the field)."""
    raw_spec = data.pop("spec", None)
    if raw_spec is None:
        return None
    if not isinstance(raw_spec, Mapping):
        msg = f"{where}: spec: expected an object"
        raise DatasetError(msg)
    return SpecBundle.from_dict(raw_spec, f"{where}: spec")


def _episodes(raw_eps: Any, where: str, version: int) -> dict[int, EpisodeProvenance]:
    """The ``episodes`` object (index -> provenance), sorted by index."""
    if not isinstance(raw_eps, Mapping):
        msg = f"{where}: episodes: expected an object (episode index -> provenance)"
        raise DatasetError(msg)
    episodes: dict[int, EpisodeProvenance] = {}
    for key, entry in raw_eps.items():
        try:
            index = int(key)
        except (TypeError, ValueError):
            msg = f"{where}: episodes: key {key!r} is not an episode index"
            raise DatasetError(msg) from None
        episodes[index] = EpisodeProvenance.from_dict(entry, f"{where}: episodes.{key}", version)
    return dict(sorted(episodes.items()))


def _migrate_v1(data: dict[str, Any], fallback: Sequence[str] | None) -> dict[str, Any]:
    """Version 1 (unversioned) keys -> version 2 (episode entries migrate on parse)."""
    out = dict(data)
    disc = out.pop("discretizer", None)
    action_map = out.pop("action_map", None)
    names = out.pop("actions", None)
    if isinstance(names, Mapping):  # an action-map dict under "actions"
        action_map, names = names, names.get("names")
    if names is None and action_map is None and fallback:
        names = list(fallback)
    augment = out.pop("augment", None)
    if disc is not None:
        spec = dict(disc) if isinstance(disc, Mapping) else disc
        if isinstance(spec, dict):
            spec["actions"] = action_map if action_map is not None else {"names": names}
            if augment:
                spec["augment"] = augment
        out["spec"] = spec
    elif names is not None:
        out["actions"] = names
    runs: dict[str, Any] = {}
    ingest = out.pop("ingest", None)
    if isinstance(ingest, Mapping):
        if ingest.get("topic_map") is not None:
            out["topic_map"] = ingest["topic_map"]
        if "report" in ingest:
            runs["ingest"] = ingest["report"]
    for old, new in (("discretize", "discretize"), ("augment_run", "augment")):
        if old in out:
            runs[new] = out.pop(old)
    if runs:
        out["runs"] = runs
    return out

"""Merge LeRobot v3.0 datasets of the same features into one, without re-encoding video.

``merge_datasets([A, B, ...], out)`` writes the episodes of A, then B, ...
(each in its own order) through :meth:`DatasetWriter.add_episode`:

- **video**: every episode keeps its encoded segment; the source files are
  adopted (hard-linked, copied where links fail) and renumbered into the
  output's chunk/file layout. Nothing is decoded or re-encoded, except that
  a source without stored pixel histograms (e.g. written by lerobot) is
  decoded once to count its pixels (statistics stay exact);
- **data**: the numeric columns are copied, ``episode_index`` / ``index`` /
  ``task_index`` renumbered (tasks re-indexed in order of appearance);
- **statistics**: per-episode statistics are copied; the dataset's are
  recomputed exactly (numeric quantiles over every frame, pixel quantiles
  from the merged histograms), as a single write would have them;
- **provenance**: each episode keeps its source episode's provenance record
  (:class:`~dockrl.datasets.lerobot.sidecar.EpisodeProvenance`: the recording it came
  from) with ``source_dataset`` (the source as given) and ``source_episode``;
  the other sidecar keys are the first source's, and ``runs["merge"]`` lists
  the sources.

The sources must agree on fps and on every feature (dtype, shape, names —
so action names — and a video's codec, size and pixel format), and on the
sidecar's spec / action names when present; a mismatch is a
:class:`~dockrl.errors.DatasetError` naming the source and the field. The
sources are only read; an error leaves nothing at ``out``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from dockrl.datasets.lerobot.info import DEFAULT_FEATURE_NAMES, INFO_PATH, Feature
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.reuse import PixelSource
from dockrl.datasets.lerobot.sidecar import Sidecar, agreement_problem, merge_sidecars
from dockrl.datasets.lerobot.values import EpisodeTasks
from dockrl.datasets.lerobot.writer import DatasetWriter
from dockrl.errors import DatasetError
from dockrl.io.outputs import refuse_existing
from dockrl.progress import Progress, emit

#: Video stream properties that must agree (a segment is copied as encoded).
VIDEO_KEYS = ("video.codec", "video.pix_fmt", "video.height", "video.width")


@dataclass(frozen=True)
class MergeResult:
    """What :func:`merge_datasets` wrote."""

    output: Path
    n_episodes: int
    n_frames: int
    sources: tuple[str, ...]


def _feature_mismatch(key: str, a: Feature, b: Feature) -> str | None:
    for name, va, vb in (
        ("dtype", a.dtype, b.dtype),
        ("shape", list(a.shape), list(b.shape)),
        ("names", a.names, b.names),
    ):
        if va != vb:
            return f"features.{key}.{name}: {vb} differs from {va}"
    if a.is_video:
        ia, ib = a.info or {}, b.info or {}
        for name in VIDEO_KEYS:
            if ia.get(name) != ib.get(name):
                return f"features.{key}.info.{name}: {ib.get(name)} differs from {ia.get(name)}"
    return None


def check_compatible(first: DatasetReader, other: DatasetReader, name: str) -> None:
    """Raise a one-line DatasetError naming ``name`` and the field where they differ."""
    where = f"{name}: {other.root / INFO_PATH}"
    if other.info.fps != first.info.fps:
        msg = f"{where}: fps: {other.info.fps} differs from {first.info.fps} in {first.root}"
        raise DatasetError(msg)
    fa = {k: f for k, f in first.info.features.items() if k not in DEFAULT_FEATURE_NAMES}
    fb = {k: f for k, f in other.info.features.items() if k not in DEFAULT_FEATURE_NAMES}
    for key in sorted(set(fa) ^ set(fb)):
        side = "missing" if key in fa else "not in the first dataset"
        msg = f"{where}: features.{key}: {side} ({first.root})"
        raise DatasetError(msg)
    for key, feat in fa.items():
        problem = _feature_mismatch(key, feat, fb[key])
        if problem is not None:
            msg = f"{where}: {problem} in {first.root}"
            raise DatasetError(msg)
    problem = agreement_problem(first.sidecar, other.sidecar)
    if problem is not None:
        msg = f"{name}: meta/dockrl.json: {problem} ({first.root})"
        raise DatasetError(msg)


def merge_datasets(
    sources: Sequence[str | Path],
    out: str | Path,
    *,
    names: Sequence[str] | None = None,
    overwrite: bool = False,
    metadata: dict[str, Any] | None = None,
    origins: Sequence[str | None] | None = None,
    sidecar: Sidecar | None = None,
    annotate: Callable[[Sidecar], Sidecar] | None = None,
    progress: Progress | None = None,
) -> MergeResult:
    """Merge dataset directories ``sources`` into ``out`` (see the module docstring).

    ``names`` label the sources in errors and provenance (default: their
    paths; e.g. the hub refs they were resolved from); ``metadata`` keys
    are added to the output's sidecar; ``origins`` (one per source, None =
    keep) set the episodes' ``origin`` (e.g. ``"refine"`` for a refine
    iteration's additions). Provenance: :func:`~dockrl.datasets.lerobot.sidecar.merge_sidecars`,
    unless ``sidecar`` is given (written as it is: e.g. the shards of one
    ingest, whose merged dataset is that ingest's); ``annotate`` maps the
    merged sidecar before it is written (e.g. the refine loop's provenance of
    the added episodes).
    """
    labels = _labels(sources, names)
    dst = Path(out)
    readers = _open_inputs(sources, labels, dst, overwrite)
    if sidecar is None:
        sidecar = _merged_sidecar(readers, labels, origins)
    sidecar = replace(sidecar, extra={**sidecar.extra, **(metadata or {})})
    if annotate is not None:
        sidecar = annotate(sidecar)
    first = readers[0]
    numeric = [
        k
        for k, f in first.info.features.items()
        if k not in DEFAULT_FEATURE_NAMES and not f.is_visual
    ]
    total = sum(r.num_episodes for r in readers)
    n_frames = 0
    with DatasetWriter(
        dst,
        fps=first.info.fps,
        features=first.info.features,
        robot_type=first.info.robot_type,
        overwrite=overwrite,
    ) as writer:
        for reader in readers:
            for new, length in _copy_episodes(reader, writer, numeric):
                n_frames += length
                emit(progress, "merge", unit="episodes", done=new + 1, total=total)
        for key, value in sidecar.to_dict().items():
            writer.set_metadata(key, value)
    return MergeResult(dst, total, n_frames, tuple(labels))


def _merged_sidecar(
    readers: list[DatasetReader], labels: list[str], origins: Sequence[str | None] | None
) -> Sidecar:
    sources_run = [
        {"dataset": label, "episodes": r.num_episodes, "frames": r.num_frames}
        for r, label in zip(readers, labels, strict=True)
    ]
    return merge_sidecars(
        [(r.sidecar, r.num_episodes) for r in readers],
        labels=labels,
        origins=origins,
        summary={"sources": sources_run},
    )


def _labels(sources: Sequence[str | Path], names: Sequence[str] | None) -> list[str]:
    if not sources:
        msg = "merge: no input dataset given"
        raise DatasetError(msg)
    labels = [str(s) for s in (names if names is not None else sources)]
    if len(labels) != len(sources):
        msg = "merge: names: one per source needed"
        raise DatasetError(msg)
    return labels


def _open_inputs(
    sources: Sequence[str | Path], labels: list[str], dst: Path, overwrite: bool
) -> list[DatasetReader]:
    """The readers of ``sources``, checked: none is the output, all agree with the first."""
    readers = [DatasetReader(s) for s in sources]
    for reader, label in zip(readers, labels, strict=True):
        if reader.root.resolve() == dst.resolve():
            msg = f"{dst}: output is the input {label}; inputs are never modified"
            raise DatasetError(msg)
    refuse_existing(dst, overwrite, inputs=[r.root for r in readers])
    for reader, label in zip(readers[1:], labels[1:], strict=True):
        check_compatible(readers[0], reader, label)
    return readers


def _copy_episodes(
    reader: DatasetReader, writer: DatasetWriter, numeric: list[str]
) -> Iterator[tuple[int, int]]:
    """Append every episode of ``reader`` to ``writer`` (pixels reused as encoded, stored
    statistics of the ``numeric`` features kept); yields each new episode's index, length."""
    pixels = PixelSource(reader)
    for i in range(reader.num_episodes):
        ep = reader.episode(i, decode_video=False, decode_images=False)
        stored = reader.episode_stats(i)
        columns = {k: ep.frames[k] for k in [*numeric, "timestamp"]}
        px = pixels.episode(i, ep.frames)
        stats = {k: stored[k] for k in [*numeric, "timestamp", "frame_index"] if k in stored}
        stats.update({k: p.stats for k, p in px.items() if p.stats is not None})
        new = writer.add_episode(
            columns,
            EpisodeTasks(reader.tasks, ep.frames["task_index"].reshape(-1)),
            visual={k: p.value for k, p in px.items()},
            histograms={k: p.histogram for k, p in px.items() if p.histogram is not None},
            stats=stats,
        )
        yield new, ep.length

"""The ``discretize`` stage: add discrete state/action columns to a LeRobot dataset.

A spec (TOML file or preset, :func:`dockrl.datasets.spec.discretizer.load_spec`)
is bound to the dataset (:func:`~dockrl.pipeline.stages.binding.bind_spec`:
every feature, component and action name must exist — else
:class:`~dockrl.errors.SpecError` naming the spec file and field, before
anything is written). The output is a new
dataset with every source feature plus ``observation.state_bins``
int64[n_vars], ``observation.state_index`` int64[1] and ``action_index``
int64[1]; its sidecar (:mod:`dockrl.datasets.lerobot.sidecar`) is the source's
with the whole spec (so ``dockrl augment`` and trainers need none),
``runs["discretize"]`` (a summary) and the episodes' provenance. Only the parquet is read and
written: an episode whose frames are all kept keeps its video segments (the
source's video files are hard-linked, byte-identical) or PNG bytes and its
pixel statistics; only an episode that lost frames to the drop rule is
decoded and re-encoded (streaming). A coverage report goes beside the
output (``<out>.coverage/``).

**Dropped frames** (``out_of_range = "drop"``): the episode shrinks and its
timestamps are renumbered ``frame_index / fps``. ``next.reward`` of a
dropped frame folds onto the nearest earlier kept frame (max of the
rewards), so a goal-reaching action whose frame was dropped credits the
last kept frame; ``next.done`` is True only on the last kept frame (as the
source's last frame was), ``next.success`` likewise if the source episode
succeeded. An episode left with no frames is omitted (listed in the
summary); output episodes keep their provenance record, with
``source_episode`` = their index in the source.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.datasets.lerobot.info import DEFAULT_FEATURE_NAMES, Feature
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.reuse import Pixels, PixelSource
from dockrl.datasets.lerobot.sidecar import EpisodeProvenance, Sidecar
from dockrl.datasets.lerobot.stats import Stats
from dockrl.datasets.lerobot.tables import column_to_numpy
from dockrl.datasets.lerobot.values import EpisodeTasks
from dockrl.datasets.lerobot.video import CODEC_NAMES, VideoConfig
from dockrl.datasets.lerobot.writer import DatasetWriter
from dockrl.datasets.spec.discretizer import SpecBundle, load_spec
from dockrl.errors import DatasetError, SpecError
from dockrl.evaluation.visits import coverage_counts
from dockrl.io.outputs import refuse_existing
from dockrl.pipeline.stages.binding import (
    Binding,
    actions_of,
    bind_spec,
    require_discretized,
    states_of,
)
from dockrl.pipeline.stages.coverage import write_coverage_report
from dockrl.progress import Progress, emit
from dockrl.training.demos import Demonstration, demos_from_columns

STATE_BINS = "observation.state_bins"
STATE_INDEX = "observation.state_index"
ACTION_INDEX = "action_index"
DISCRETE_COLUMNS = (STATE_BINS, STATE_INDEX, ACTION_INDEX)

Frames = dict[str, NDArray[Any]]


def drop_frames(frames: Frames, keep: NDArray[np.bool_]) -> Frames | None:
    """Keep only frames where ``keep``; rewards/done/success follow the module's rule.

    >>> out = drop_frames({"next.reward": np.array([[0.], [0.], [1.]]),
    ...                    "next.done": np.array([[False], [False], [True]])},
    ...                   np.array([True, True, False]))
    >>> out["next.reward"][:, 0].tolist(), out["next.done"][:, 0].tolist()
    ([0.0, 1.0], [False, True])
    """
    idx = np.flatnonzero(keep)
    if idx.size == 0:
        return None
    if idx.size == len(keep):
        return frames
    out = {k: v[idx] for k, v in frames.items()}
    if "next.reward" in frames:
        reward = np.asarray(frames["next.reward"])
        folded = np.maximum.reduceat(reward[idx[0] :], idx - idx[0], axis=0)
        out["next.reward"] = folded.astype(reward.dtype)
    for key in ("next.done", "next.success"):
        if key in frames:
            flags = np.asarray(frames[key])
            new = np.zeros_like(flags[idx])
            new[-1] = flags[-1] if key == "next.done" else np.any(flags, axis=0)
            out[key] = new
    return out


def discretize_frames(
    frames: Frames, binding: Binding, where: str
) -> tuple[Frames | None, NDArray[np.bool_]]:
    """Add the discrete columns to one episode; returns (kept frames or None, keep mask)."""
    disc = binding.discretizer
    states = states_of(frames, binding)
    action_index = actions_of(frames, binding, f"{where}: {binding.action_feature}")
    keep = disc.keep_mask(states)
    try:
        bins, index = disc.transform(states)
    except SpecError as err:
        raise SpecError(f"{where}: {err}") from err
    new = {k: v for k, v in frames.items() if k not in DISCRETE_COLUMNS}
    new[STATE_BINS] = bins
    new[STATE_INDEX] = index.reshape(-1, 1)
    new[ACTION_INDEX] = action_index.reshape(-1, 1)
    return drop_frames(new, keep), keep


def discrete_features(source: Mapping[str, Feature], bundle: SpecBundle) -> dict[str, Feature]:
    """Source features (defaults and old discrete columns removed) plus the discrete columns."""
    out = {
        k: f
        for k, f in source.items()
        if k not in DEFAULT_FEATURE_NAMES and k not in DISCRETE_COLUMNS
    }
    names = list(bundle.discretizer.names)
    out[STATE_BINS] = Feature("int64", (len(names),), names)
    out[STATE_INDEX] = Feature("int64", (1,), ["state_index"])
    out[ACTION_INDEX] = Feature("int64", (1,), list(bundle.actions.names))
    return out


def frame_tasks(frames: Mapping[str, NDArray[Any]], reader: DatasetReader) -> EpisodeTasks:
    """The task of every frame (``task_index`` into the source's tasks)."""
    ti = np.asarray(frames["task_index"]).reshape(-1)
    if ti.size and (ti.min() < 0 or ti.max() >= len(reader.tasks)):
        bad = int(ti.max()) if ti.max() >= len(reader.tasks) else int(ti.min())
        msg = f"{reader.root}: task_index: {bad} outside the {len(reader.tasks)} tasks"
        raise DatasetError(msg)
    return EpisodeTasks(reader.tasks, ti)


def kept_tasks(tasks: EpisodeTasks, keep: NDArray[np.bool_]) -> EpisodeTasks:
    """The tasks of the kept frames."""
    return EpisodeTasks(tasks.texts, np.asarray(tasks.index)[keep])


def unchanged_stats(
    out: Frames, source: Frames, reader: DatasetReader, index: int
) -> dict[str, Stats]:
    """Episode statistics of the columns of ``out`` that are the source's own arrays.

    A column a stage did not touch is the very array it read (frames are
    only copied where they change), so its stored statistics still hold.
    """
    same = [k for k, v in out.items() if source.get(k) is v]
    if not same:
        return {}
    stored = reader.episode_stats(index)
    return {k: stored[k] for k in same if k in stored}


def write_frames_dataset(
    out: Path,
    reader: DatasetReader,
    features: Mapping[str, Feature],
    episodes: Iterable[tuple[Frames, EpisodeTasks, Mapping[str, Pixels], Mapping[str, Stats]]],
    metadata: Callable[[], Mapping[str, Any]],
    *,
    overwrite: bool = False,
    dataset_stats: Callable[[], Mapping[str, Stats]] | None = None,
) -> Path:
    """Write ``(columns, tasks, pixels, stats)`` episodes atomically with ``reader``'s fps.

    ``stats`` are episode statistics of columns copied unchanged (not
    recomputed, see :func:`unchanged_stats`).

    Numeric columns are written as whole episodes; each visual feature's
    :class:`~dockrl.datasets.lerobot.reuse.Pixels` is the source's encoded video or
    images (reused: not decoded, and the episode keeps its timestamps) or
    the changed frames, encoded streaming. ``metadata()`` is called after the
    last episode (so it can describe them) and its keys go to
    ``meta/dockrl.json``; ``dataset_stats()`` gives visual features'
    dataset statistics when copied from the source. An exception anywhere
    leaves nothing at ``out``.
    """
    numeric = [k for k, f in features.items() if k not in DEFAULT_FEATURE_NAMES and not f.is_visual]
    with DatasetWriter(
        out,
        fps=reader.info.fps,
        features=features,
        robot_type=reader.info.robot_type,
        video=source_video_config(reader),
        overwrite=overwrite,
    ) as writer:
        for frames, tasks, pixels, copied in episodes:
            columns = {k: frames[k] for k in numeric}
            stats = {k: v for k, v in copied.items() if k in numeric or k == "frame_index"}
            if all(p.reused for p in pixels.values()) and "timestamp" in frames:
                columns["timestamp"] = frames["timestamp"]
                stats.update({k: v for k, v in copied.items() if k == "timestamp"})
            stats.update({k: p.stats for k, p in pixels.items() if p.stats is not None})
            writer.add_episode(
                columns,
                tasks,
                visual={k: p.value for k, p in pixels.items()},
                histograms={k: p.histogram for k, p in pixels.items() if p.histogram is not None},
                stats=stats,
            )
        for key, value in metadata().items():
            writer.set_metadata(key, value)
        for key, given in (dataset_stats() if dataset_stats is not None else {}).items():
            writer.set_dataset_stats(key, given)
        return writer.finalize()


def every_frame_kept(reader: DatasetReader, binding: Binding) -> bool:
    """Whether the spec keeps every frame of the dataset (one pass over its state columns)."""
    feats = reader.info.features
    needed = sorted({f for f, _ in binding.columns} | {f for _, f, _, _ in binding.flags})
    table = reader.table(needed)
    frames = {c: column_to_numpy(table.column(c), feats[c], f"{reader.root}: {c}") for c in needed}
    return bool(np.all(binding.discretizer.keep_mask(states_of(frames, binding))))


def source_video_config(reader: DatasetReader) -> VideoConfig:
    """Re-encode videos with the source's codec (H.264 stays H.264, else AV1)."""
    by_name = {name: lib for lib, name in CODEC_NAMES.items()}
    for key in reader.info.video_keys:
        info = reader.info.features[key].info or {}
        if by_name.get(str(info.get("video.codec"))) == "libx264":
            return VideoConfig(codec="libx264", preset="veryfast", crf=23)
    return VideoConfig()


def check_output(
    source: Path, out: Path, overwrite: bool, spec: str | Path | SpecBundle | None = None
) -> None:
    """Refuse to write over the source or (without ``overwrite``) an existing dataset,
    or an ``out`` that contains the source or the spec file (:func:`refuse_existing`)."""
    if out.resolve() == source.resolve():
        msg = f"{out}: output is the source dataset; the source is never modified"
        raise DatasetError(msg)
    spec_file = [spec] if isinstance(spec, str | Path) else []
    refuse_existing(out, overwrite, inputs=[source, *spec_file])


def output_metadata(
    reader: DatasetReader,
    bundle: SpecBundle,
    src: Path,
    n_episodes: int,
    run: tuple[str, dict[str, Any]],
    episodes: Mapping[int, EpisodeProvenance],
) -> dict[str, Any]:
    """The sidecar a discretize / augment stage writes (:meth:`Sidecar.derive` of the
    source's: its keys carried, the spec whole, the episodes' provenance, ``run``).

    ``run`` is ``(stage, summary)``; SpecError naming ``src`` when no episode is
    left (every frame dropped).
    """
    if n_episodes == 0:
        msg = f"{src}: every frame was dropped by the out_of_range = 'drop' policy"
        raise SpecError(msg)
    return reader.sidecar.derive(spec=bundle, episodes=episodes, run=run).to_dict()


@dataclass
class DiscretizeResult:
    """What :func:`discretize_dataset` wrote."""

    output: Path
    n_episodes: int
    n_frames: int
    dropped_frames: int
    dropped_episodes: list[int] = field(default_factory=list)
    coverage_dir: Path | None = None
    coverage: dict[str, Any] = field(default_factory=dict)

    @property
    def summary(self) -> dict[str, Any]:
        """Counts (:class:`~dockrl.pipeline.stages.result.StageResult`)."""
        return {
            "episodes": self.n_episodes,
            "frames": self.n_frames,
            "dropped_frames": self.dropped_frames,
            "dropped_episodes": list(self.dropped_episodes),
        }


def coverage_dir_for(out: Path) -> Path:
    """Where ``discretize`` writes the coverage report of ``out``: ``<out>.coverage``."""
    return out.parent / f"{out.name}.coverage"


def discretize_dataset(
    source: str | Path,
    out: str | Path,
    spec: str | Path | SpecBundle,
    *,
    overwrite: bool = False,
    coverage: bool = True,
    progress: Progress | None = None,
) -> DiscretizeResult:
    """The ``dockrl discretize`` stage; see the module docstring."""
    src, dst = Path(source), Path(out)
    bundle = spec if isinstance(spec, SpecBundle) else load_spec(spec)
    reader = DatasetReader(src)
    binding = bind_spec(bundle, reader)
    check_output(src, dst, overwrite, spec)
    if coverage:  # the report beside the output follows the same rule
        refuse_existing(coverage_dir_for(dst), overwrite, inputs=[src, dst])
    provenance = reader.sidecar
    pixels = PixelSource(reader)
    if pixels.keys and not pixels.stored and every_frame_kept(reader, binding):
        pixels = PixelSource(reader, copy_stats=True)  # the source's pixel stats hold as they are
    episodes = _Episodes(reader, binding, provenance, pixels, DiscretizeResult(dst, 0, 0, 0))
    features = discrete_features(reader.info.features, bundle)
    write_frames_dataset(
        dst,
        reader,
        features,
        episodes.produce(progress),
        lambda: episodes.metadata(bundle),
        overwrite=overwrite,
        dataset_stats=pixels.dataset_stats if pixels.copy_stats else None,
    )
    result = episodes.result
    if coverage:
        counts = coverage_counts(np.concatenate(episodes.indices), bundle.discretizer)
        report = write_coverage_report(
            counts,
            bundle.discretizer,
            coverage_dir_for(dst),
            title=dst.name,
            extra={"dataset": str(dst)},
            overwrite=overwrite,
        )
        result.coverage_dir = report.output
        result.coverage = report.summary
    return result


class _Episodes:
    """The source's episodes discretized, one at a time (memory flat), with what they kept
    and dropped counted into ``result`` as the writer pulls them."""

    def __init__(
        self,
        reader: DatasetReader,
        binding: Binding,
        provenance: Sidecar,
        pixels: PixelSource,
        result: DiscretizeResult,
    ) -> None:
        self.reader = reader
        self.binding = binding
        self.provenance = provenance
        self.pixels = pixels
        self.result = result
        self.meta: dict[int, EpisodeProvenance] = {}
        self.indices: list[NDArray[np.int64]] = []  # state indices, for the coverage

    def produce(
        self, progress: Progress | None
    ) -> Iterator[tuple[Frames, EpisodeTasks, dict[str, Pixels], dict[str, Stats]]]:
        """``write_frames_dataset``'s episodes: the kept frames of each (none: skipped)."""
        reader, result, src = self.reader, self.result, self.reader.root
        for i in range(reader.num_episodes):
            ep = reader.episode(i, decode_video=False, decode_images=False)
            where = f"{src}: episode {ep.index}"
            tasks = frame_tasks(ep.frames, reader)
            kept, keep = discretize_frames(ep.frames, self.binding, where)
            result.dropped_frames += int(len(keep) - keep.sum())
            emit(
                progress,
                "discretize",
                unit="episodes",
                done=ep.index + 1,
                total=reader.num_episodes,
            )
            if kept is None:
                result.dropped_episodes.append(ep.index)
                continue
            self.meta[result.n_episodes] = self.provenance.provenance(ep.index).derived(
                ep.index, str(src)
            )
            result.n_episodes += 1
            result.n_frames += int(keep.sum())
            self.indices.append(kept[STATE_INDEX].reshape(-1))
            copied = unchanged_stats(kept, ep.frames, reader, i)
            yield kept, kept_tasks(tasks, keep), self.pixels.episode(i, ep.frames, keep), copied

    def metadata(self, bundle: SpecBundle) -> dict[str, Any]:
        """The output's sidecar, once every episode is written."""
        result, src = self.result, self.reader.root
        summary = {
            "source": str(src),
            "spec": bundle.source,
            "dropped_frames": result.dropped_frames,
            "dropped_episodes": result.dropped_episodes,
        }
        run = ("discretize", summary)
        return output_metadata(self.reader, bundle, src, result.n_episodes, run, self.meta)


def load_demonstration_arrays(
    dataset: str | Path | DatasetReader, *, include_augmented: bool = True
) -> list[Demonstration]:
    """Per-episode ``Demonstration(bins, actions, rewards, episode_index)`` of a dataset.

    Reads only the parquet columns (no video). Episodes whose
    ``meta/dockrl.json["episodes"]`` entry says ``augmented: true`` are left
    out when ``include_augmented`` is False.
    """
    reader = dataset if isinstance(dataset, DatasetReader) else DatasetReader(dataset)
    feats = reader.info.features
    require_discretized(reader, (STATE_BINS, ACTION_INDEX))
    if "next.reward" not in feats:
        msg = f"{reader.root}: next.reward: column missing"
        raise DatasetError(msg)
    cols = ["episode_index", "frame_index", STATE_BINS, ACTION_INDEX, "next.reward"]
    table = reader.table(cols)
    arr = {c: column_to_numpy(table.column(c), feats[c], f"{reader.root}: {c}") for c in cols}
    ep = arr["episode_index"].reshape(-1)
    order = np.lexsort((arr["frame_index"].reshape(-1), ep))  # frames in order
    demos = demos_from_columns(
        ep[order],
        arr[STATE_BINS][order].astype(np.int64),
        arr[ACTION_INDEX][order].astype(np.int64),
        arr["next.reward"][order],
        source=str(reader.root),
    )
    if include_augmented:
        return demos
    augmented = reader.sidecar.augmented_episodes()
    return [d for d in demos if d.episode_index not in augmented]

"""The writer's episode index: tasks, ``meta/episodes`` rows and the statistics.

:class:`~dockrl.datasets.lerobot.writer.DatasetWriter` writes an episode's data
rows and video frames; this keeps what is known about the episodes so far (the
task table, one ``meta/episodes`` row per episode, each episode's statistics
and pixel histograms, the dataset statistics given by the caller) and writes
the files made from it at ``finalize``: ``meta/tasks.parquet``,
``meta/episodes/…``, ``meta/stats.json`` and ``meta/dockrl_histograms.parquet``.
Memory grows with the number of episodes, never with their length.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from dockrl.datasets.lerobot._video_files import Span
from dockrl.datasets.lerobot.info import (
    DEFAULT_EPISODES_PATH,
    HISTOGRAMS_PATH,
    STATS_PATH,
    TASKS_PATH,
    Feature,
)
from dockrl.datasets.lerobot.stats import ImageHistogram, Stats, dataset_stats, numeric_stats
from dockrl.datasets.lerobot.tables import (
    episode_row,
    write_episodes,
    write_histograms,
    write_tasks,
)
from dockrl.errors import DatasetError, FeatureError

NDArray = npt.NDArray[Any]


class EpisodeIndex:
    """Tasks, episode rows and statistics of the episodes written so far.

    ``features`` is the writer's feature table (the same dict: the writer adds
    the probed video info to it before :meth:`write`); ``visual`` and
    ``videos`` its image/video and video keys.
    """

    def __init__(
        self, root: Path, features: dict[str, Feature], visual: list[str], videos: list[str]
    ) -> None:
        self.root = root
        self.features = features
        self.visual = visual
        self.videos = videos
        self.tasks: dict[str, int] = {}
        self.rows: list[dict[str, Any]] = []
        self.episode_stats: list[dict[str, Stats]] = []
        self.histograms: list[dict[str, ImageHistogram]] = []
        #: visual features some episode came without a histogram for
        self.hist_missing: set[str] = set()
        #: dataset statistics given by the caller (``set_dataset_stats``)
        self.dataset_stats: dict[str, Stats] = {}
        self.total_frames = 0

    @property
    def num_episodes(self) -> int:
        return len(self.rows)

    def task_id(self, task: str) -> int:
        """The index of ``task`` in the task table (a new task is added)."""
        known = self.tasks.get(task)
        if known is not None:
            return known
        if not isinstance(task, str) or not task:
            msg = f"{self.root}: task: expected a non-empty string, got {task!r}"
            raise FeatureError(msg)
        return self.tasks.setdefault(task, len(self.tasks))

    def fill_defaults(
        self,
        columns: dict[str, Any],
        stats: dict[str, Stats],
        timestamps: NDArray,
        task_ids: NDArray,
    ) -> None:
        """Add the default columns of the next episode to ``columns``, and their
        statistics to ``stats`` (unless given there)."""
        n = len(task_ids)
        start = self.total_frames
        defaults: dict[str, NDArray] = {
            "timestamp": np.asarray(timestamps, dtype=np.float32),
            "frame_index": np.arange(n, dtype=np.int64),
            "episode_index": np.full(n, self.num_episodes, dtype=np.int64),
            "index": np.arange(start, start + n, dtype=np.int64),
            "task_index": np.asarray(task_ids, dtype=np.int64),
        }
        for key, values in defaults.items():
            columns[key] = values
            if key not in stats:
                stats[key] = numeric_stats(values[:, None])

    def add(
        self,
        stats: dict[str, Stats],
        task_ids: NDArray,
        data_loc: tuple[int, int],
        spans: Mapping[str, Span],
        hists: Mapping[str, ImageHistogram],
    ) -> int:
        """Record the episode whose rows were written to data file ``data_loc``
        (chunk, file); returns its index."""
        n = len(task_ids)
        ep = self.num_episodes
        start = self.total_frames
        for key, hist in hists.items():
            stats[key] = hist.stats()
        self.hist_missing.update(k for k in self.visual if k not in hists)
        self.histograms.append(dict(hists))
        # stats in feature order, as lerobot
        stats = {k: stats[k] for k in self.features if k in stats}
        uniq, first = np.unique(task_ids, return_index=True)
        names = [int(i) for i in uniq[np.argsort(first)]]  # in order of appearance
        by_index = {i: t for t, i in self.tasks.items()}
        base: dict[str, Any] = {
            "episode_index": ep,
            "tasks": [by_index[i] for i in names],
            "length": n,
            "data/chunk_index": data_loc[0],
            "data/file_index": data_loc[1],
            "dataset_from_index": start,
            "dataset_to_index": start + n,
        }
        for key in self.videos:
            span = spans[key]
            base[f"videos/{key}/chunk_index"] = span.chunk
            base[f"videos/{key}/file_index"] = span.file
            base[f"videos/{key}/from_timestamp"] = span.from_timestamp
            base[f"videos/{key}/to_timestamp"] = span.to_timestamp
        base["meta/episodes/chunk_index"] = 0
        base["meta/episodes/file_index"] = 0
        self.rows.append(episode_row(base, stats))
        self.episode_stats.append(stats)
        self.total_frames += n
        return ep

    def global_stats(
        self, data_files: Sequence[Path], cache: Mapping[str, Sequence[Any]] | None
    ) -> dict[str, Stats]:
        """The dataset statistics (``meta/stats.json``) pooled from the episodes'."""
        missing = [k for k in self.visual if k in self.hist_missing and k not in self.dataset_stats]
        if missing:
            msg = (
                f"{self.root}: {missing[0]}: episodes without pixel histograms need the"
                " dataset statistics (set_dataset_stats)"
            )
            raise DatasetError(msg)
        return dataset_stats(
            self.features,
            self.episode_stats,
            data_files,
            self.histograms,
            self.dataset_stats,
            columns=cache,
        )

    def write(
        self, tmp: Path, data_files: Sequence[Path], cache: Mapping[str, Sequence[Any]] | None
    ) -> None:
        """Write the task table, the episode rows, the statistics and the histograms."""
        from dockrl.datasets.lerobot.stats import write_stats

        write_tasks(list(self.tasks), tmp / TASKS_PATH)
        write_episodes(
            self.rows,
            self.features,
            tmp / DEFAULT_EPISODES_PATH.format(chunk_index=0, file_index=0),
        )
        write_stats(self.global_stats(data_files, cache), tmp / STATS_PATH)
        if self.visual and not self.hist_missing:
            write_histograms(self.histograms, self.visual, tmp / HISTOGRAMS_PATH)

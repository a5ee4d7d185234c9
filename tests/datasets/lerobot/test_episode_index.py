"""Tests of the writer's episode index (dockrl/datasets/lerobot/_episode_index.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.lerobot._episode_index import EpisodeIndex
from dockrl.datasets.lerobot._video_files import Span
from dockrl.datasets.lerobot.info import Feature, default_features
from dockrl.datasets.lerobot.stats import Stats, numeric_stats
from dockrl.errors import DatasetError, FeatureError


def _index(tmp_path: Path, visual: bool = False) -> EpisodeIndex:
    feats = {"action": Feature("int64", (1,))}
    if visual:
        feats["cam"] = Feature("video", (4, 4, 3), ["height", "width", "channels"])
    feats.update(default_features())
    keys = ["cam"] if visual else []
    return EpisodeIndex(tmp_path / "ds", feats, keys, keys)


def _episode(index: EpisodeIndex, tasks: list[str], spans: dict[str, Span] | None = None) -> int:
    task_ids = np.asarray([index.task_id(t) for t in tasks], dtype=np.int64)
    n = len(tasks)
    columns: dict[str, object] = {"action": np.zeros((n, 1), np.int64)}
    stats: dict[str, Stats] = {"action": numeric_stats(np.zeros((n, 1)))}
    index.fill_defaults(columns, stats, np.arange(n) / 2.0, task_ids)  # type: ignore[arg-type]
    return index.add(stats, task_ids, (0, 3), spans or {}, {})


def test_rows_count_frames_across_episodes_and_list_tasks_in_order_of_appearance(
    tmp_path: Path,
) -> None:
    index = _index(tmp_path)
    assert _episode(index, ["b", "a", "b"]) == 0
    assert _episode(index, ["a", "c"]) == 1
    assert index.tasks == {"b": 0, "a": 1, "c": 2}
    assert index.num_episodes == 2 and index.total_frames == 5
    first, second = index.rows
    assert first["tasks"] == ["b", "a"] and second["tasks"] == ["a", "c"]
    assert (second["dataset_from_index"], second["dataset_to_index"]) == (3, 5)
    assert (second["data/chunk_index"], second["data/file_index"]) == (0, 3)
    # statistics in feature order (as lerobot), the default columns' computed here
    assert list(index.episode_stats[1]) == [
        "action", "timestamp", "frame_index", "episode_index", "index", "task_index"
    ]  # fmt: skip
    assert index.episode_stats[1]["index"]["min"].tolist() == [3]


def test_fill_defaults_numbers_frames_from_the_frames_so_far(tmp_path: Path) -> None:
    index = _index(tmp_path)
    _episode(index, ["a", "a"])
    columns: dict[str, object] = {}
    given = {"timestamp": numeric_stats(np.full((3, 1), 9.0))}
    index.fill_defaults(columns, given, np.zeros(3), np.zeros(3, np.int64))  # type: ignore[arg-type]
    assert columns["index"].tolist() == [2, 3, 4]  # type: ignore[attr-defined]
    assert columns["episode_index"].tolist() == [1, 1, 1]  # type: ignore[attr-defined]
    assert given["timestamp"]["max"].tolist() == [9.0]  # a given statistic is kept


def test_video_spans_go_into_the_row(tmp_path: Path) -> None:
    index = _index(tmp_path, visual=True)
    _episode(index, ["a"], {"cam": Span(1, 2, 0.5, 1.0)})
    row = index.rows[0]
    assert [row[f"videos/cam/{k}"] for k in ("chunk_index", "file_index")] == [1, 2]
    assert (row["videos/cam/from_timestamp"], row["videos/cam/to_timestamp"]) == (0.5, 1.0)
    assert index.hist_missing == {"cam"}  # no histogram given for it


def test_errors(tmp_path: Path) -> None:
    index = _index(tmp_path, visual=True)
    with pytest.raises(FeatureError, match=r"ds: task: expected a non-empty string, got ''"):
        index.task_id("")
    _episode(index, ["a"], {"cam": Span(0, 0, 0.0, 0.5)})
    with pytest.raises(DatasetError, match=r"ds: cam: episodes without pixel histograms need"):
        index.global_stats([], None)

"""The input of :meth:`~dockrl.datasets.lerobot.writer.DatasetWriter.add_episode`, checked.

A whole episode comes as columns (one per numeric feature), the task of
each frame and, per image/video feature, reused pixels (a
:class:`~dockrl.datasets.lerobot._video_files.SourceVideo` segment or encoded image
bytes) or an iterable of frames. These functions check each part and take
its episode statistics; the writer stores the result (files, spans, rows).
Errors name the episode and feature (``where``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from dockrl.datasets.lerobot._video_files import SourceVideo
from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.stats import ImageHistogram, Stats, numeric_stats
from dockrl.datasets.lerobot.tables import encode_png
from dockrl.datasets.lerobot.values import EpisodeTasks, check_column, check_image
from dockrl.errors import DatasetError, FeatureError

NDArray = npt.NDArray[Any]

#: Default columns whose episode statistics a caller may give (unchanged from a source).
COPYABLE_STATS = ("timestamp", "frame_index")


def numeric_columns(
    features: Mapping[str, Feature],
    columns: Mapping[str, Any],
    n: int,
    stats: Mapping[str, Stats],
    where: str,
) -> tuple[dict[str, Any], dict[str, Stats]]:
    """Each numeric feature's checked (n, ...) column and the episode statistics.

    A feature's (or :data:`COPYABLE_STATS` column's) statistics given in
    ``stats`` are kept, the others computed.

    >>> cols, st = numeric_columns({"a": Feature("int64", (1,))}, {"a": [1, 3]}, 2, {}, "ep")
    >>> cols["a"].ravel().tolist(), st["a"]["max"].tolist()
    ([1, 3], [3])
    """
    out: dict[str, Any] = {}
    ep_stats: dict[str, Stats] = {k: stats[k] for k in COPYABLE_STATS if k in stats}
    for key, feat in features.items():
        if not feat.is_visual:
            out[key] = check_column(columns[key], feat, n, f"{where}: {key}")
            given = stats.get(key)
            ep_stats[key] = numeric_stats(out[key]) if given is None else given
    return out, ep_stats


def task_indices(tasks: Sequence[str] | EpisodeTasks, task_id: Callable[[str], int]) -> NDArray:
    """The task index of every frame; ``task_id`` maps a task text to its index.

    >>> task_indices(["b", "a", "b"], {"a": 0, "b": 1}.__getitem__).tolist()
    [1, 0, 1]
    """
    if isinstance(tasks, EpisodeTasks):
        ids = np.asarray([task_id(t) for t in tasks.texts], dtype=np.int64)
        return ids[np.asarray(tasks.index, dtype=np.int64).reshape(-1)]
    return np.asarray([task_id(t) for t in tasks], dtype=np.int64)


def episode_timestamps(columns: Mapping[str, Any], n: int, fps: int, where: str) -> NDArray:
    """The ``timestamp`` column, checked, else ``frame_index / fps``; shape (n,).

    >>> episode_timestamps({}, 3, 10, "ep").tolist()
    [0.0, 0.1, 0.2]
    """
    ts = columns.get("timestamp")
    if ts is None:
        return np.arange(n, dtype=np.float64) / fps
    return check_column(ts, Feature("float32", (1,)), n, f"{where}: timestamp").reshape(-1)


def is_encoded(value: object) -> bool:
    """Encoded images (reused as they are): an object array (of bytes).

    >>> is_encoded(np.array([b"png"], dtype=object)), is_encoded(np.zeros((1, 2, 2, 3)))
    (True, False)
    """
    return isinstance(value, np.ndarray) and value.dtype == object


def reused_pixel_stats(
    key: str,
    value: object,
    feat: Feature,
    histograms: Mapping[str, ImageHistogram],
    stats: Mapping[str, Stats],
    where: str,
) -> ImageHistogram | Stats:
    """The statistics of reused pixels (a :class:`SourceVideo` segment or
    :func:`is_encoded` images): their exact histogram, else their given stats.

    A :class:`SourceVideo` fits only a video feature, encoded images only an
    image feature.
    """
    if isinstance(value, SourceVideo) != feat.is_video:
        msg = f"{where}: a {feat.dtype} feature cannot take {type(value).__name__}"
        raise FeatureError(msg)
    if key in histograms:
        return histograms[key]
    if key in stats:
        return stats[key]
    msg = f"{where}: reused pixels need histograms[{key!r}] or stats[{key!r}]"
    raise DatasetError(msg)


def encode_frames(
    frames: Iterable[Any],
    feat: Feature,
    n: int,
    where: str,
    add: Callable[[NDArray], None] | None = None,
) -> tuple[ImageHistogram, list[bytes] | None]:
    """Check ``n`` frames one at a time, histogram them and hand each to ``add``
    (a video encoder) or, without ``add``, encode it as PNG.

    Returns the histogram and the PNG bytes (None with ``add``); one frame
    is in memory at a time. More or fewer than ``n`` frames is an error.
    """
    hist = ImageHistogram()
    pngs: list[bytes] | None = None if add is not None else []
    count = 0
    for frame in frames:
        if count == n:
            count += 1
            break
        img = check_image(frame, feat, f"{where}: frame {count}")
        if add is not None:  # first: a threaded encoder works during the histogram
            add(img)
        elif pngs is not None:
            pngs.append(encode_png(img))
        hist.add(img)
        count += 1
    if count != n:
        msg = f"{where}: {'more' if count > n else count} frames for {n} rows"
        raise FeatureError(msg)
    return hist, pngs

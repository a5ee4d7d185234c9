"""Stream episodes into a LeRobot v3.0 dataset, atomically.

>>> import tempfile, numpy as np
>>> from dockrl.datasets.lerobot.info import Feature
>>> root = Path(tempfile.mkdtemp()) / "demo"
>>> feats = {"observation.state": Feature("float32", (2,), ["x", "y"]),
...          "action": Feature("int64", (1,))}
>>> with DatasetWriter(root, fps=10, features=feats) as w:
...     for t in range(3):
...         w.add_frame({"observation.state": [t, 0.0], "action": [t % 2]}, task="go")
...     w.save_episode()
0
>>> sorted(p.name for p in (root / "meta").iterdir())
['dockrl.json', 'episodes', 'info.json', 'stats.json', 'tasks.parquet']
>>> import shutil; shutil.rmtree(root.parent)

Everything is written under a hidden sibling directory ``.{name}.tmp-XXXX``
and moved to ``root`` by :meth:`DatasetWriter.finalize` (called on a clean
exit of the ``with`` block); an exception, Ctrl-C or a killed process leaves
nothing at ``root``. The temporary records its owner pid; a later writer of
the same ``root`` removes one whose owner is gone (``temporaries.py``).
``meta/dockrl.json`` records each data and video file's size and SHA-256
(:mod:`~dockrl.datasets.lerobot.checksums`); parquet pages carry CRC32s.
Memory is bounded by one episode: numeric values and
PNG bytes of the current episode are buffered, video frames are encoded as
they arrive. Data/video files roll over at ``data_files_size_in_mb`` /
``video_files_size_in_mb`` and ``chunks_size`` files per chunk directory.

The writer's private parts: ``_episode_input`` checks a whole episode's
columns, ``_data_files`` appends the data parquet files, ``_cameras`` (over
``_video_files``) holds every camera's video files, and ``_episode_index``
the tasks, ``meta/episodes`` rows and statistics written at ``finalize``.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa

from dockrl.datasets.lerobot._cameras import Cameras
from dockrl.datasets.lerobot._data_files import DataFiles
from dockrl.datasets.lerobot._episode_index import EpisodeIndex
from dockrl.datasets.lerobot._episode_input import (
    encode_frames,
    episode_timestamps,
    is_encoded,
    numeric_columns,
    reused_pixel_stats,
    task_indices,
)
from dockrl.datasets.lerobot._video_files import SourceVideo, Span
from dockrl.datasets.lerobot.checksums import file_record, records_to_dict
from dockrl.datasets.lerobot.info import (
    DEFAULT_CHUNKS_SIZE,
    DEFAULT_DATA_FILE_SIZE_IN_MB,
    DEFAULT_FEATURE_NAMES,
    DEFAULT_VIDEO_FILE_SIZE_IN_MB,
    SIDECAR_PATH,
    DatasetInfo,
    Feature,
    default_features,
    write_info,
)
from dockrl.datasets.lerobot.stats import ImageHistogram, Stats, numeric_stats
from dockrl.datasets.lerobot.tables import (
    column_array,
    data_schema,
    encode_png,
)
from dockrl.datasets.lerobot.values import (
    EpisodeTasks,
    check_image,
    check_value,
    encoded_images,
)
from dockrl.datasets.lerobot.video import VideoConfig
from dockrl.errors import DatasetError, FeatureError
from dockrl.io.oserrors import os_errors_as
from dockrl.io.outputs import is_nonempty, refuse_existing
from dockrl.io.temporaries import make_temp_dir, move_into_place

NDArray = npt.NDArray[Any]


def _user_features(
    root: Path, features: Mapping[str, Feature], use_videos: bool
) -> dict[str, Feature]:
    """The features the caller fills (defaults left out), visual ones as video or image."""
    user: dict[str, Feature] = {}
    for key, feat in features.items():
        if key in DEFAULT_FEATURE_NAMES:
            continue  # filled by the writer (e.g. features copied from a reader)
        if not isinstance(feat, Feature):
            msg = f"{root}: features.{key}: expected a Feature, got {type(feat).__name__}"
            raise FeatureError(msg)
        if feat.is_visual:
            dtype = "video" if (feat.dtype == "video" and use_videos) else "image"
            feat = Feature(dtype, feat.shape, feat.names or ["height", "width", "channels"])
        user[key] = feat
    if not user:
        msg = f"{root}: features: need at least one feature besides the defaults"
        raise FeatureError(msg)
    return user


class DatasetWriter:
    """Write a LeRobot v3.0 dataset episode by episode (a context manager)."""

    @os_errors_as(DatasetError)
    def __init__(
        self,
        root: str | Path,
        *,
        fps: int,
        features: Mapping[str, Feature],
        robot_type: str | None = None,
        video: VideoConfig | None = None,
        camera_video: Mapping[str, VideoConfig] | None = None,
        use_videos: bool = True,
        overwrite: bool = False,
        chunks_size: int = DEFAULT_CHUNKS_SIZE,
        data_files_size_in_mb: float = DEFAULT_DATA_FILE_SIZE_IN_MB,
        video_files_size_in_mb: float = DEFAULT_VIDEO_FILE_SIZE_IN_MB,
    ) -> None:
        self.root = Path(root)
        if isinstance(fps, bool) or not isinstance(fps, int) or fps <= 0:
            msg = f"{self.root}: fps: must be a positive integer, got {fps!r}"
            raise DatasetError(msg)
        if chunks_size <= 0:
            msg = f"{self.root}: chunks_size: must be positive, got {chunks_size}"
            raise DatasetError(msg)
        refuse_existing(self.root, overwrite)
        self.overwrite = overwrite
        self.fps = fps
        self.video_config = video or VideoConfig()
        user = _user_features(self.root, features, use_videos)
        self.features: dict[str, Feature] = {**user, **default_features()}
        self._user = user
        self._visual = [k for k, f in user.items() if f.is_visual]
        self._videos = [k for k, f in user.items() if f.is_video]
        self.info = DatasetInfo(
            fps=fps,
            features=self.features,
            robot_type=robot_type,
            chunks_size=chunks_size,
            data_files_size_in_mb=data_files_size_in_mb,
            video_files_size_in_mb=video_files_size_in_mb,
        )
        # owner pid recorded inside; siblings left by a killed writer are removed first
        self.tmp = make_temp_dir(self.root.parent, self.root.name)
        self._index = EpisodeIndex(self.root, self.features, self._visual, self._videos)
        self._metadata: dict[str, Any] = {}
        self._data = DataFiles(
            self.tmp,
            self.info.data_file,
            chunks_size=chunks_size,
            file_size_mb=data_files_size_in_mb,
        )
        videos = {k: user[k] for k in self._videos}
        self._cameras = Cameras(
            self.root, self.tmp, self.info, videos, self.video_config, camera_video or {}
        )
        self._closed = False
        self._reset_episode()

    # --- context manager -------------------------------------------------
    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is not None:
            self.abort()
            return
        if not self._closed:
            try:
                self.finalize()
            except BaseException:
                self.abort()
                raise

    # --- frames ----------------------------------------------------------
    def _reset_episode(self) -> None:
        self._buf: dict[str, list[Any]] = {k: [] for k in self._user}
        self._buf_tasks: list[int] = []
        self._buf_timestamps: list[float] = []
        self._ep_hist = {k: ImageHistogram() for k in self._visual}
        self._cameras.new_episode()
        #: videos of this episode adopted whole at save_episode (None in every frame)
        self._deferred: set[str] = set()

    @property
    def num_episodes(self) -> int:
        """Episodes saved so far."""
        return self._index.num_episodes

    def _check_value(self, key: str, value: Any) -> NDArray:
        feat = self._user[key]
        where = f"{self.root}: frame {len(self._buf_tasks)} of episode {self.num_episodes}: {key}"
        if feat.is_visual:
            return check_image(value, feat, where)
        return check_value(value, feat, where)

    @os_errors_as(DatasetError)
    def add_frame(self, frame: Mapping[str, Any], task: str) -> None:
        """Buffer one frame of the current episode (videos are encoded now).

        ``frame`` maps every declared feature to its value; ``timestamp``
        may be given (default ``frame_index / fps``); the other default
        columns are filled by the writer and ignored if present.
        """
        if self._closed:
            msg = f"{self.root}: writer is closed"
            raise DatasetError(msg)
        if not isinstance(task, str) or not task:
            msg = f"{self.root}: task: expected a non-empty string, got {task!r}"
            raise FeatureError(msg)
        missing = [k for k in self._user if k not in frame]
        if missing:
            msg = f"{self.root}: frame {len(self._buf_tasks)}: missing feature(s) {missing}"
            raise FeatureError(msg)
        unknown = [k for k in frame if k not in self._user and k not in DEFAULT_FEATURE_NAMES]
        if unknown:
            msg = f"{self.root}: frame {len(self._buf_tasks)}: unknown feature(s) {unknown}"
            raise FeatureError(msg)
        first = not self._buf_tasks
        if first:
            self._deferred = {k for k in self._videos if frame[k] is None}
        self._check_deferred(frame)
        values = {k: self._check_value(k, frame[k]) for k in self._user if k not in self._deferred}
        if first:
            self._cameras.start([k for k in self._videos if k not in self._deferred])
        for key, value in values.items():
            feat = self._user[key]
            if feat.is_video:  # queued first: the encoder thread works during the histogram
                self._cameras.encoder(key).add(value)
            if feat.is_visual:
                self._ep_hist[key].add(value)
            if feat.dtype == "image":
                self._buf[key].append(encode_png(value))
            elif not feat.is_video:
                self._buf[key].append(value)
        ts = frame.get("timestamp")
        k = len(self._buf_tasks)
        self._buf_timestamps.append(
            float(np.asarray(ts).reshape(-1)[0]) if ts is not None else k / self.fps
        )
        self._buf_tasks.append(self._index.task_id(task))

    def _check_deferred(self, frame: Mapping[str, Any]) -> None:
        """A video given as None on an episode's first frame is None on all its frames."""
        for key in self._videos:
            if (frame[key] is None) != (key in self._deferred):
                state = "None" if key in self._deferred else "given"
                msg = (
                    f"{self.root}: frame {len(self._buf_tasks)} of episode {self.num_episodes}: "
                    f"{key}: the episode's frames so far are {state}; every frame must agree "
                    "(fill_video switches a deferred video to frames)"
                )
                raise FeatureError(msg)

    @os_errors_as(DatasetError)
    def fill_video(self, key: str, frames: Iterable[NDArray]) -> None:
        """Encode a deferred video's frames so far; the episode's next frames give ``key``.

        For a camera whose frames were deferred (``None`` in :meth:`add_frame`,
        to be adopted whole by :meth:`save_episode`) that must be encoded after
        all: ``frames`` are its images of the frames added so far, in order.
        """
        if key not in self._deferred:
            msg = f"{self.root}: {key}: not a deferred video of the current episode"
            raise DatasetError(msg)
        n = len(self._buf_tasks)
        self._cameras.start([key])
        where = f"{self.root}: episode {self.num_episodes}: {key}"
        encode = self._cameras.encoder(key).add
        hist, _ = encode_frames(frames, self._user[key], n, where, encode)
        self._ep_hist[key] = hist
        self._deferred.discard(key)

    def start_new_video_files(self) -> None:
        """The next episode starts new video files (instead of appending to the open ones).

        Ingest starts one per recording, so that how recordings are grouped
        (one writer, or shards merged afterwards) never changes an encoding.
        """
        self._cameras.roll()

    # --- episodes ---------------------------------------------------------
    @os_errors_as(DatasetError)
    def save_episode(
        self, videos: Mapping[str, tuple[SourceVideo, ImageHistogram]] | None = None
    ) -> int:
        """Write the buffered frames as the next episode; returns its index.

        ``videos`` gives each deferred video (``None`` in every frame) as an
        encoded segment of exactly this episode's frames, adopted as it is
        (nothing decoded), with the pixel histogram its statistics come from.
        """
        n = len(self._buf_tasks)
        if n == 0:
            msg = f"{self.root}: episode {self.num_episodes}: no frames were added"
            raise FeatureError(msg)
        videos = dict(videos or {})
        if set(videos) != self._deferred:
            msg = (
                f"{self.root}: episode {self.num_episodes}: videos: expected segments for "
                f"{sorted(self._deferred)}, got {sorted(videos)}"
            )
            raise FeatureError(msg)
        columns: dict[str, Any] = {}
        stats: dict[str, Stats] = {}
        for key, feat in self._user.items():
            if feat.is_video:
                continue
            columns[key] = self._buf[key]
            if not feat.is_visual:
                stats[key] = numeric_stats(np.stack(self._buf[key]))
        spans = {k: self._cameras.own_span(k, n) for k in self._cameras.starts}
        hists = dict(self._ep_hist)
        for key, (source, hist) in videos.items():
            spans[key] = self._cameras.adopt(key, source)
            hists[key] = hist
        ep = self._commit(
            columns,
            stats,
            np.asarray(self._buf_timestamps, dtype=np.float32),
            np.asarray(self._buf_tasks, dtype=np.int64),
            spans,
            hists,
        )
        self._reset_episode()
        return ep

    @os_errors_as(DatasetError)
    def add_episode(
        self,
        columns: Mapping[str, Any],
        tasks: Sequence[str] | EpisodeTasks,
        *,
        visual: Mapping[str, SourceVideo | NDArray | Iterable[NDArray]] | None = None,
        histograms: Mapping[str, ImageHistogram] | None = None,
        stats: Mapping[str, Stats] | None = None,
    ) -> int:
        """Write a whole episode at once (no frame loop); returns its index.

        ``columns`` maps every numeric feature to its (T, ...) values (an
        optional ``timestamp`` column is kept; other default columns are
        ignored); ``tasks`` is the task text of each frame (or an
        :class:`~dockrl.datasets.lerobot.values.EpisodeTasks`). ``stats`` may give
        the episode statistics of numeric features (and of ``timestamp`` /
        ``frame_index``) whose values are copied unchanged from a source,
        so they are not recomputed. Each image/video
        feature comes in ``visual`` as one of: a :class:`SourceVideo` segment
        (video: its file is adopted, nothing decoded), an object array of
        encoded image bytes (image: stored as they are), or an iterable of
        (H, W, 3) uint8 frames (encoded streaming, one frame in memory). The
        first two need the episode's pixel statistics: its exact
        ``histograms[key]`` or, failing that, its ``stats[key]`` (then the
        dataset statistics of that feature must be given with
        :meth:`set_dataset_stats`).
        """
        if self._closed:
            msg = f"{self.root}: writer is closed"
            raise DatasetError(msg)
        if self._buf_tasks:
            msg = f"{self.root}: episode {self.num_episodes}: add_episode after add_frame"
            raise DatasetError(msg)
        n = len(tasks)
        ep_where = f"{self.root}: episode {self.num_episodes}"
        if n == 0:
            msg = f"{ep_where}: no frames"
            raise FeatureError(msg)
        visual = dict(visual or {})
        missing = [k for k in self._user if k not in columns and k not in visual]
        if missing:
            msg = f"{ep_where}: missing feature(s) {missing}"
            raise FeatureError(msg)
        given_h, given_s = dict(histograms or {}), dict(stats or {})
        out_cols, ep_stats = numeric_columns(self._user, columns, n, given_s, ep_where)
        task_ids = task_indices(tasks, self._index.task_id)
        timestamps = episode_timestamps(columns, n, self.fps, ep_where)
        hists: dict[str, ImageHistogram] = {}
        spans: dict[str, Span] = {}
        for key in self._visual:
            given = (given_h, given_s)
            self._episode_visual(
                key, visual[key], n, given, ep_where, out_cols, ep_stats, hists, spans
            )
        return self._commit(out_cols, ep_stats, timestamps, task_ids, spans, hists)

    def _episode_visual(
        self,
        key: str,
        value: Any,
        n: int,
        given: tuple[dict[str, ImageHistogram], dict[str, Stats]],
        ep_where: str,
        out_cols: dict[str, Any],
        ep_stats: dict[str, Stats],
        hists: dict[str, ImageHistogram],
        spans: dict[str, Span],
    ) -> None:
        """One image/video feature of :meth:`add_episode`: adopted, stored or encoded."""
        feat = self._user[key]
        where = f"{ep_where}: {key}"
        if isinstance(value, SourceVideo) or is_encoded(value):
            pixel_stats = reused_pixel_stats(key, value, feat, *given, where)
            if isinstance(pixel_stats, ImageHistogram):
                hists[key] = pixel_stats
            else:
                ep_stats[key] = pixel_stats
            if isinstance(value, SourceVideo):
                spans[key] = self._cameras.adopt(key, value)
            elif isinstance(value, np.ndarray):
                out_cols[key] = encoded_images(value, n, where)
        elif feat.is_video:  # encoded streaming into this episode's video file
            self._cameras.start([key])
            hists[key], _ = encode_frames(value, feat, n, where, self._cameras.encoder(key).add)
            spans[key] = self._cameras.own_span(key, n)
        else:
            hists[key], out_cols[key] = encode_frames(value, feat, n, where)

    def _commit(
        self,
        columns: dict[str, Any],
        stats: dict[str, Stats],
        timestamps: NDArray,
        task_ids: NDArray,
        spans: Mapping[str, Span],
        hists: Mapping[str, ImageHistogram],
    ) -> int:
        """Write one episode's data rows and record its meta/episodes row."""
        self._index.fill_defaults(columns, stats, timestamps, task_ids)
        data_loc = self._write_data(columns)
        return self._index.add(stats, task_ids, data_loc, spans, hists)

    def _write_data(self, columns: dict[str, Any]) -> tuple[int, int]:
        """Append the episode's rows to the data files; its (chunk, file)."""
        schema = data_schema(self.features)
        arrays = [column_array(columns[f.name], self.features[f.name]) for f in schema]
        numeric = [f.name for f in schema if not self.features[f.name].is_visual]
        table = pa.Table.from_arrays(arrays, schema=schema)
        return self._data.write(table, numeric)

    # --- metadata -----------------------------------------------------------
    def set_metadata(self, key: str, value: Any) -> None:
        """Store ``value`` (JSON-serializable) under ``key`` in ``meta/dockrl.json``."""
        try:
            json.dumps(value)
        except (TypeError, ValueError) as err:
            msg = f"{self.root}: {SIDECAR_PATH}: {key}: not JSON-serializable: {err}"
            raise DatasetError(msg) from err
        self._metadata[str(key)] = value

    def set_dataset_stats(self, key: str, stats: Stats) -> None:
        """Give the dataset statistics of a feature (``meta/stats.json``), not computed.

        Needed for an image/video feature when some episode came without an
        exact histogram (pixels reused from a source that stores none);
        otherwise the writer merges the episodes' histograms, which is exact.
        For a feature whose every value is a source's, unchanged, its
        statistics may be given so the column is not read back.
        """
        if key not in self.features:
            msg = f"{self.root}: {key}: not a feature of the dataset"
            raise FeatureError(msg)
        self._index.dataset_stats[key] = {k: np.asarray(v) for k, v in stats.items()}

    # --- finish ---------------------------------------------------------------
    def _close_files(self) -> None:
        self._data.close()
        self._cameras.close()

    @os_errors_as(DatasetError)
    def finalize(self) -> Path:
        """Write the metadata and move the dataset into place; returns ``root``."""
        if self._closed:
            msg = f"{self.root}: writer is already finalized or aborted"
            raise DatasetError(msg)
        if self._buf_tasks:
            msg = (
                f"{self.root}: episode {self.num_episodes}: {len(self._buf_tasks)} frames "
                "were added but save_episode() was not called"
            )
            raise DatasetError(msg)
        if not self.num_episodes:
            msg = f"{self.root}: no episodes were saved"
            raise DatasetError(msg)
        self._close_files()
        self._cameras.with_video_info(self.features)
        self.info.features = self.features
        self.info.total_episodes = self.num_episodes
        self.info.total_frames = self._index.total_frames
        self.info.total_tasks = len(self._index.tasks)
        self.info.splits = {"train": f"0:{self.num_episodes}"}
        if not self._videos:
            self.info.video_path = None
        self._index.write(self.tmp, self._data.files, self._data.cache)
        self._record_files()
        (self.tmp / SIDECAR_PATH).write_text(json.dumps(self._metadata, indent=2) + "\n")
        write_info(self.info, self.tmp)
        self._closed = True
        self._move_into_place()
        return self.root

    def _record_files(self) -> None:
        """Every data and video file's size and SHA-256 -> the sidecar's ``files``."""
        records = {p: file_record(p) for p in self._data.files}
        records.update(self._cameras.records())
        rel = {p.relative_to(self.tmp).as_posix(): r for p, r in records.items()}
        self._metadata["files"] = records_to_dict(rel)

    def _move_into_place(self) -> None:
        if is_nonempty(self.root) and not self.overwrite:
            shutil.rmtree(self.tmp, ignore_errors=True)
            msg = f"{self.root}: appeared while writing; not overwriting it"
            raise DatasetError(msg)
        move_into_place(self.tmp, self.root)

    def abort(self) -> None:
        """Discard everything written; ``root`` is left untouched."""
        self._data.abort()
        self._cameras.abort()
        self._closed = True
        shutil.rmtree(self.tmp, ignore_errors=True)


def write_dataset(
    root: str | Path,
    episodes: Iterable[tuple[Mapping[str, npt.ArrayLike], str]],
    *,
    fps: int,
    features: Mapping[str, Feature],
    metadata: Mapping[str, Any] | None = None,
    **kwargs: Any,
) -> Path:
    """Write small data in one call: ``episodes`` yields ``(columns, task)``.

    ``columns`` maps each feature to an array stacked over frames (T, ...);
    ``kwargs`` go to :class:`DatasetWriter` (``robot_type``, ``video`` ...).
    """
    with DatasetWriter(root, fps=fps, features=features, **kwargs) as writer:
        for key, value in (metadata or {}).items():
            writer.set_metadata(key, value)
        for columns, task in episodes:
            arrays = {k: np.asarray(v) for k, v in columns.items()}
            lengths = {len(v) for v in arrays.values()}
            if len(lengths) != 1:
                msg = f"{root}: episode {writer.num_episodes}: columns differ in length {lengths}"
                raise FeatureError(msg)
            for t in range(lengths.pop()):
                writer.add_frame({k: v[t] for k, v in arrays.items()}, task)
            writer.save_episode()
        return writer.finalize()

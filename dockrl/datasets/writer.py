"""Stream episodes into a LeRobot v3.0 dataset, atomically.

>>> import tempfile, numpy as np
>>> from dockrl.datasets.info import Feature
>>> root = Path(tempfile.mkdtemp()) / "demo"
>>> feats = {"observation.state": Feature("float32", (2,), ["x", "y"]),
...          "action": Feature("int64", (1,))}
>>> with DatasetWriter(root, fps=10, features=feats) as w:
...     for t in range(3):
...         w.add_frame({"observation.state": [t, 0.0], "action": [t % 2]}, task="go")
...     w.save_episode()
0
>>> sorted(p.name for p in (root / "meta").iterdir())
['episodes', 'info.json', 'stats.json', 'tasks.parquet']
>>> import shutil; shutil.rmtree(root.parent)

Everything is written under a hidden sibling directory ``.{name}.tmp-XXXX``
and moved to ``root`` by :meth:`DatasetWriter.finalize` (called on a clean
exit of the ``with`` block); an exception, Ctrl-C or a killed process leaves
nothing at ``root``. Memory is bounded by one episode: numeric values and
PNG bytes of the current episode are buffered, video frames are encoded as
they arrive. Data/video files roll over at ``data_files_size_in_mb`` /
``video_files_size_in_mb`` and ``chunks_size`` files per chunk directory.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import uuid
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.parquet as pq

from dockrl.datasets.info import (
    DEFAULT_CHUNKS_SIZE,
    DEFAULT_DATA_FILE_SIZE_IN_MB,
    DEFAULT_EPISODES_PATH,
    DEFAULT_FEATURE_NAMES,
    DEFAULT_VIDEO_FILE_SIZE_IN_MB,
    SIDECAR_PATH,
    STATS_PATH,
    TASKS_PATH,
    DatasetInfo,
    Feature,
    default_features,
    write_info,
)
from dockrl.datasets.stats import ImageHistogram, Stats, aggregate_numeric, numeric_stats
from dockrl.datasets.tables import (
    column_array,
    data_schema,
    encode_png,
    episode_row,
    write_episodes,
    write_tasks,
)
from dockrl.datasets.video import VideoConfig, VideoEncoder, probe_video_info
from dockrl.errors import DatasetError, FeatureError

NDArray = npt.NDArray[Any]


def next_file_index(chunk: int, file: int, chunks_size: int) -> tuple[int, int]:
    """The (chunk, file) after this one; a chunk holds ``chunks_size`` files.

    >>> next_file_index(0, 0, 1000), next_file_index(0, 999, 1000)
    ((0, 1), (1, 0))
    """
    file += 1
    if file >= chunks_size:
        return chunk + 1, 0
    return chunk, file


def _is_nonempty(path: Path) -> bool:
    if path.is_dir():
        return any(path.iterdir())
    return path.exists()


class _VideoSlot:
    """The open video file of one camera and where its episodes start."""

    def __init__(self) -> None:
        self.chunk, self.file = 0, 0
        self.encoder: VideoEncoder | None = None
        self.from_timestamp = 0.0


class DatasetWriter:
    """Write a LeRobot v3.0 dataset episode by episode (a context manager)."""

    def __init__(
        self,
        root: str | Path,
        *,
        fps: int,
        features: Mapping[str, Feature],
        robot_type: str | None = None,
        video: VideoConfig | None = None,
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
        if _is_nonempty(self.root) and not overwrite:
            msg = f"{self.root}: already exists (pass overwrite=True to replace it)"
            raise DatasetError(msg)
        self.overwrite = overwrite
        self.fps = fps
        self.video_config = video or VideoConfig()
        user: dict[str, Feature] = {}
        for key, feat in features.items():
            if key in DEFAULT_FEATURE_NAMES:
                continue  # filled by the writer (e.g. features copied from a reader)
            if not isinstance(feat, Feature):
                msg = f"{self.root}: features.{key}: expected a Feature, got {type(feat).__name__}"
                raise FeatureError(msg)
            if feat.is_visual:
                dtype = "video" if (feat.dtype == "video" and use_videos) else "image"
                feat = Feature(dtype, feat.shape, feat.names or ["height", "width", "channels"])
            user[key] = feat
        if not user:
            msg = f"{self.root}: features: need at least one feature besides the defaults"
            raise FeatureError(msg)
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
        self.root.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = self.root.parent / f".{self.root.name}.tmp-{uuid.uuid4().hex[:8]}"
        self.tmp.mkdir()
        self._tasks: dict[str, int] = {}
        self._metadata: dict[str, Any] = {}
        self._episode_rows: list[dict[str, Any]] = []
        self._episode_stats: list[dict[str, Stats]] = []
        self._global_hist = {k: ImageHistogram() for k in self._visual}
        self._data_chunk, self._data_file = 0, 0
        self._data_writer: pq.ParquetWriter | None = None
        self._data_files: list[Path] = []
        self._slots = {k: _VideoSlot() for k in self._videos}
        self._total_frames = 0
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
        self._ep_video_from: dict[str, tuple[int, int, float]] = {}

    @property
    def num_episodes(self) -> int:
        """Episodes saved so far."""
        return len(self._episode_rows)

    def _check_value(self, key: str, value: Any) -> NDArray:
        feat = self._user[key]
        where = f"{self.root}: frame {len(self._buf_tasks)} of episode {self.num_episodes}: {key}"
        if feat.is_visual:
            return self._check_image(value, feat, where)
        arr = np.asarray(value)
        if arr.shape == ():
            arr = arr.reshape(1)
        if arr.shape != feat.shape:
            msg = f"{where}: expected shape {list(feat.shape)}, got {list(arr.shape)}"
            raise FeatureError(msg)
        target = np.dtype(feat.dtype)
        if arr.dtype.kind in "fc" and target.kind in "iub":
            if not np.all(np.isfinite(arr)) or not np.all(arr == np.round(arr)):
                msg = f"{where}: expected {feat.dtype} values, got non-integer {arr.tolist()}"
                raise FeatureError(msg)
        elif arr.dtype.kind not in "biuf":
            msg = f"{where}: expected {feat.dtype} values, got dtype {arr.dtype}"
            raise FeatureError(msg)
        return arr.astype(target)

    def _check_image(self, value: Any, feat: Feature, where: str) -> NDArray:
        arr = np.asarray(value)
        h, w, c = feat.shape
        if arr.shape == (c, h, w) and arr.shape != (h, w, c):
            arr = np.transpose(arr, (1, 2, 0))
        if arr.shape != (h, w, c):
            msg = f"{where}: expected an image of shape [{h}, {w}, {c}], got {list(arr.shape)}"
            raise FeatureError(msg)
        if arr.dtype.kind == "f":
            if arr.size and (np.nanmin(arr) < 0.0 or np.nanmax(arr) > 1.0):
                msg = f"{where}: float images must be in [0, 1]"
                raise FeatureError(msg)
            arr = np.round(arr * 255.0).astype(np.uint8)
        elif arr.dtype != np.uint8:
            msg = f"{where}: expected uint8 (or float in [0, 1]) pixels, got {arr.dtype}"
            raise FeatureError(msg)
        return np.ascontiguousarray(arr)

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
        values = {k: self._check_value(k, frame[k]) for k in self._user}
        if not self._buf_tasks:
            self._start_episode_videos()
        for key, value in values.items():
            feat = self._user[key]
            if feat.is_video:  # queued first: the encoder thread works during the histogram
                encoder = self._slots[key].encoder
                if encoder is None:  # pragma: no cover - opened by _start_episode_videos
                    raise DatasetError(f"{self.root}: {key}: no open video file")
                encoder.add(value)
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
        self._buf_tasks.append(self._tasks.setdefault(task, len(self._tasks)))

    def _start_episode_videos(self) -> None:
        for key in self._videos:
            slot = self._slots[key]
            enc = slot.encoder
            full = enc is not None and enc.size_in_mb >= self.info.video_files_size_in_mb
            if enc is not None and enc.frames > 0 and full:
                enc.close()
                slot.chunk, slot.file = next_file_index(
                    slot.chunk, slot.file, self.info.chunks_size
                )
                slot.encoder = None
            if slot.encoder is None:
                h, w, _ = self._user[key].shape
                path = self.tmp / self.info.video_file(key, slot.chunk, slot.file)
                slot.encoder = VideoEncoder(
                    path, width=w, height=h, fps=self.fps, config=self.video_config
                )
            self._ep_video_from[key] = (
                slot.chunk,
                slot.file,
                slot.encoder.frames / self.fps,
            )

    # --- episodes ---------------------------------------------------------
    def save_episode(self) -> int:
        """Write the buffered frames as the next episode; returns its index."""
        n = len(self._buf_tasks)
        if n == 0:
            msg = f"{self.root}: episode {self.num_episodes}: no frames were added"
            raise FeatureError(msg)
        ep = self.num_episodes
        start = self._total_frames
        columns: dict[str, Any] = {}
        stats: dict[str, Stats] = {}
        for key, feat in self._user.items():
            if feat.is_video:
                continue
            columns[key] = self._buf[key]
            if not feat.is_visual:
                stats[key] = numeric_stats(np.stack(self._buf[key]))
        defaults: dict[str, NDArray] = {
            "timestamp": np.asarray(self._buf_timestamps, dtype=np.float32),
            "frame_index": np.arange(n, dtype=np.int64),
            "episode_index": np.full(n, ep, dtype=np.int64),
            "index": np.arange(start, start + n, dtype=np.int64),
            "task_index": np.asarray(self._buf_tasks, dtype=np.int64),
        }
        for key, values in defaults.items():
            columns[key] = values
            stats[key] = numeric_stats(values[:, None])
        for key in self._visual:
            stats[key] = self._ep_hist[key].stats()
            self._global_hist[key].merge(self._ep_hist[key])
        # stats in feature order, as lerobot
        stats = {k: stats[k] for k in self.features if k in stats}
        self._write_data(columns)
        names = list(dict.fromkeys(self._buf_tasks))
        by_index = {i: t for t, i in self._tasks.items()}
        base: dict[str, Any] = {
            "episode_index": ep,
            "tasks": [by_index[i] for i in names],
            "length": n,
            "data/chunk_index": self._ep_data_loc[0],
            "data/file_index": self._ep_data_loc[1],
            "dataset_from_index": start,
            "dataset_to_index": start + n,
        }
        for key in self._videos:
            chunk, file, t0 = self._ep_video_from[key]
            base[f"videos/{key}/chunk_index"] = chunk
            base[f"videos/{key}/file_index"] = file
            base[f"videos/{key}/from_timestamp"] = t0
            base[f"videos/{key}/to_timestamp"] = t0 + n / self.fps
        base["meta/episodes/chunk_index"] = 0
        base["meta/episodes/file_index"] = 0
        self._episode_rows.append(episode_row(base, stats))
        self._episode_stats.append(stats)
        self._total_frames += n
        self._reset_episode()
        return ep

    def _write_data(self, columns: dict[str, Any]) -> None:
        schema = data_schema(self.features)
        arrays = [column_array(columns[f.name], self.features[f.name]) for f in schema]
        table = pa.Table.from_arrays(arrays, schema=schema)
        if self._data_writer is None:
            path = self.tmp / self.info.data_file(self._data_chunk, self._data_file)
            path.parent.mkdir(parents=True, exist_ok=True)
            self._data_writer = pq.ParquetWriter(path, schema)
            self._data_files.append(path)
        self._ep_data_loc = (self._data_chunk, self._data_file)
        self._data_writer.write_table(table)
        size_mb = self._data_files[-1].stat().st_size / (1024 * 1024)
        if size_mb >= self.info.data_files_size_in_mb:
            self._data_writer.close()
            self._data_writer = None
            self._data_chunk, self._data_file = next_file_index(
                self._data_chunk, self._data_file, self.info.chunks_size
            )

    # --- metadata -----------------------------------------------------------
    def set_metadata(self, key: str, value: Any) -> None:
        """Store ``value`` (JSON-serializable) under ``key`` in ``meta/dockrl.json``."""
        try:
            json.dumps(value)
        except (TypeError, ValueError) as err:
            msg = f"{self.root}: {SIDECAR_PATH}: {key}: not JSON-serializable: {err}"
            raise DatasetError(msg) from err
        self._metadata[str(key)] = value

    # --- finish ---------------------------------------------------------------
    def _close_files(self) -> None:
        if self._data_writer is not None:
            self._data_writer.close()
            self._data_writer = None
        for slot in self._slots.values():
            if slot.encoder is not None:
                slot.encoder.close()

    def _global_stats(self) -> dict[str, Stats]:
        numeric = [k for k, f in self.features.items() if not f.is_visual]
        parts: dict[str, list[NDArray]] = {k: [] for k in numeric}
        for path in self._data_files:
            table = pq.read_table(path, columns=numeric)
            for key in numeric:
                col = table.column(key).combine_chunks()
                if pa.types.is_fixed_size_list(col.type):
                    flat = col.flatten().to_numpy(zero_copy_only=False)
                    parts[key].append(flat.reshape(len(col), -1))
                else:
                    parts[key].append(col.to_numpy(zero_copy_only=False).reshape(-1, 1))
        out: dict[str, Stats] = {}
        for key in self.features:
            per_episode = [s[key] for s in self._episode_stats]
            if key in self._global_hist:
                out[key] = self._global_hist[key].stats()
            else:
                out[key] = aggregate_numeric(per_episode, np.concatenate(parts[key]))
        return out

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
        if not self._episode_rows:
            msg = f"{self.root}: no episodes were saved"
            raise DatasetError(msg)
        self._close_files()
        for key in self._videos:
            first = self.tmp / self.info.video_file(key, 0, 0)
            feat = self.features[key]
            self.features[key] = Feature(
                feat.dtype, feat.shape, feat.names, probe_video_info(first)
            )
        self.info.features = self.features
        self.info.total_episodes = self.num_episodes
        self.info.total_frames = self._total_frames
        self.info.total_tasks = len(self._tasks)
        self.info.splits = {"train": f"0:{self.num_episodes}"}
        if not self._videos:
            self.info.video_path = None
        write_tasks(list(self._tasks), self.tmp / TASKS_PATH)
        write_episodes(
            self._episode_rows,
            self.features,
            self.tmp / DEFAULT_EPISODES_PATH.format(chunk_index=0, file_index=0),
        )
        from dockrl.datasets.stats import write_stats

        write_stats(self._global_stats(), self.tmp / STATS_PATH)
        if self._metadata:
            (self.tmp / SIDECAR_PATH).write_text(json.dumps(self._metadata, indent=2) + "\n")
        write_info(self.info, self.tmp)
        self._closed = True
        self._move_into_place()
        return self.root

    def _move_into_place(self) -> None:
        old: Path | None = None
        if self.root.exists():
            if _is_nonempty(self.root) and not self.overwrite:
                shutil.rmtree(self.tmp, ignore_errors=True)
                msg = f"{self.root}: appeared while writing; not overwriting it"
                raise DatasetError(msg)
            old = self.root.parent / f".{self.root.name}.old-{uuid.uuid4().hex[:8]}"
            os.replace(self.root, old)
        os.replace(self.tmp, self.root)
        if old is not None:
            if old.is_dir():
                shutil.rmtree(old, ignore_errors=True)
            else:
                old.unlink(missing_ok=True)

    def abort(self) -> None:
        """Discard everything written; ``root`` is left untouched."""
        if self._data_writer is not None:
            with contextlib.suppress(Exception):
                self._data_writer.close()
            self._data_writer = None
        for slot in self._slots.values():
            if slot.encoder is not None:
                slot.encoder.abort()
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

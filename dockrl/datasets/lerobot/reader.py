"""Read a LeRobot v3.0 dataset (written by dockrl or by lerobot) as numpy.

>>> # reader = DatasetReader("path/to/dataset")
>>> # ep = reader.episode(0); ep.frames["observation.state"].shape  # (T, n)

Opening checks ``codebase_version`` (:class:`~dockrl.errors.DatasetVersionError`
for v2.x and unknown versions) and that the totals in ``info.json`` agree
with ``meta/tasks.parquet``, ``meta/episodes`` and the data parquet row
counts (:class:`~dockrl.errors.DatasetConsistencyError`). Every column of an
episode is returned stacked over frames with shape ``(T, *feature.shape)``:
state (T, n), action (T, 1), images/videos (T, H, W, 3) uint8.

Nothing outside the dataset is read: every data and video path built from
``info.json``'s templates and the episodes table is resolved (symlinks
followed) and must lie under the dataset root, checked when the reader opens,
before any data or video file is touched
(:class:`~dockrl.errors.DatasetPathError` naming ``info.json`` and the field).

Corruption is an error, not data: parquet pages that carry a CRC32 are
verified on every read, and a data file whose size and SHA-256 the sidecar
records (``files``, :mod:`~dockrl.datasets.lerobot.checksums`) is compared
with them the first time it is read
(:class:`~dockrl.errors.DatasetIntegrityError` naming the file). Video files
are checked by ``dockrl verify`` (and by a writer adopting them), not on
every decode.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as pads
import pyarrow.parquet as pq

from dockrl.datasets.lerobot._video_files import SourceVideo
from dockrl.datasets.lerobot.checksums import FileRecord, check_file, parse_records
from dockrl.datasets.lerobot.info import (
    EPISODES_DIR,
    HISTOGRAMS_PATH,
    INFO_PATH,
    SIDECAR_PATH,
    STATS_PATH,
    TASKS_PATH,
    DatasetInfo,
    load_info,
)
from dockrl.datasets.lerobot.sidecar import Sidecar
from dockrl.datasets.lerobot.stats import ImageHistogram, Stats, load_stats
from dockrl.datasets.lerobot.tables import (
    READ_OPTIONS,
    arrow_problem,
    column_to_numpy,
    open_parquet,
    read_histograms,
    read_parquet,
    read_tasks,
    stats_from_row,
)
from dockrl.datasets.lerobot.video import decode_frames, iter_frames
from dockrl.errors import DatasetConsistencyError, DatasetError, DatasetPathError
from dockrl.io.jsonio import read_json_object

NDArray = npt.NDArray[Any]

_REQUIRED_EPISODE_COLUMNS = (
    "episode_index",
    "tasks",
    "length",
    "data/chunk_index",
    "data/file_index",
    "dataset_from_index",
    "dataset_to_index",
)


@dataclass(frozen=True)
class EpisodeInfo:
    """One row of ``meta/episodes`` (without the stats)."""

    index: int
    length: int
    tasks: list[str]
    dataset_from_index: int
    dataset_to_index: int
    data_chunk_index: int
    data_file_index: int
    videos: dict[str, dict[str, float]] = field(default_factory=dict)


@dataclass
class Episode:
    """An episode's frames: each column stacked over frames."""

    index: int
    tasks: list[str]
    frames: dict[str, NDArray]

    @property
    def task(self) -> str:
        """The episode's (first) task text."""
        return self.tasks[0] if self.tasks else ""

    @property
    def length(self) -> int:
        """Number of frames."""
        return len(self.frames["frame_index"]) if "frame_index" in self.frames else 0


def _dataset(path: Path) -> pads.Dataset:
    """One data file as a pyarrow dataset (page checksums verified)."""
    scan = pads.ParquetFragmentScanOptions(**READ_OPTIONS)
    return pads.dataset(
        str(path), format=pads.ParquetFileFormat(default_fragment_scan_options=scan)
    )


class DatasetReader:
    """Open a dataset root; see the module docstring for what is checked."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            msg = f"{self.root}: not a directory (no dataset here)"
            raise DatasetError(msg)
        self.info: DatasetInfo = load_info(self.root)
        self.tasks: list[str] = read_tasks(self.root / TASKS_PATH)
        self._stats_cache: tuple[int, dict[str, Stats]] | None = None
        self._files: dict[Path, tuple[pq.ParquetFile, list[tuple[int, int]]] | None] = {}
        self._checked: set[Path] = set()
        self._real_root = self.root.resolve()
        self._contained: set[Path] = set()
        self._rows = self._load_episode_rows()
        self.episodes: list[EpisodeInfo] = [self._episode_info(r) for r in self._rows]
        self._check_consistency()

    # --- loading ------------------------------------------------------------
    def _load_episode_rows(self) -> list[dict[str, Any]]:
        files = sorted((self.root / EPISODES_DIR).glob("chunk-*/file-*.parquet"))
        if not files:
            msg = f"{self.root / EPISODES_DIR}: no episodes parquet files"
            raise DatasetError(msg)
        rows: list[dict[str, Any]] = []
        for path in files:
            table = read_parquet(path)
            missing = [c for c in _REQUIRED_EPISODE_COLUMNS if c not in table.column_names]
            if missing:
                msg = f"{path}: missing column(s) {missing}"
                raise DatasetConsistencyError(msg)
            for row in table.to_pylist():
                row["_file"] = str(path)
                rows.append(row)
        rows.sort(key=lambda r: int(r["episode_index"]))
        return rows

    def _episode_info(self, row: dict[str, Any]) -> EpisodeInfo:
        videos: dict[str, dict[str, float]] = {}
        for key in self.info.video_keys:
            try:
                videos[key] = {
                    "chunk_index": int(row[f"videos/{key}/chunk_index"]),
                    "file_index": int(row[f"videos/{key}/file_index"]),
                    "from_timestamp": float(row[f"videos/{key}/from_timestamp"]),
                    "to_timestamp": float(row[f"videos/{key}/to_timestamp"]),
                }
            except (KeyError, TypeError) as err:
                msg = f"{row['_file']}: videos/{key}: missing for episode {row['episode_index']}"
                raise DatasetConsistencyError(msg) from err
        return EpisodeInfo(
            index=int(row["episode_index"]),
            length=int(row["length"]),
            tasks=[str(t) for t in row["tasks"] or []],
            dataset_from_index=int(row["dataset_from_index"]),
            dataset_to_index=int(row["dataset_to_index"]),
            data_chunk_index=int(row["data/chunk_index"]),
            data_file_index=int(row["data/file_index"]),
            videos=videos,
        )

    def _check_consistency(self) -> None:
        info_path = self.root / INFO_PATH
        n_eps = len(self.episodes)
        if n_eps != self.info.total_episodes:
            msg = (
                f"{info_path}: total_episodes: {self.info.total_episodes} but "
                f"{EPISODES_DIR} lists {n_eps} episodes"
            )
            raise DatasetConsistencyError(msg)
        if len(self.tasks) != self.info.total_tasks:
            msg = (
                f"{info_path}: total_tasks: {self.info.total_tasks} but "
                f"{TASKS_PATH} has {len(self.tasks)} tasks"
            )
            raise DatasetConsistencyError(msg)
        expected = 0
        for pos, ep in enumerate(self.episodes):
            if ep.index != pos:
                msg = f"{self._rows[pos]['_file']}: episode_index: expected {pos}, got {ep.index}"
                raise DatasetConsistencyError(msg)
            if ep.dataset_from_index != expected or ep.dataset_to_index - expected != ep.length:
                msg = (
                    f"{self._rows[pos]['_file']}: episode {pos}: dataset_from_index/"
                    f"dataset_to_index [{ep.dataset_from_index}, {ep.dataset_to_index}) do "
                    f"not follow on from {expected} with length {ep.length}"
                )
                raise DatasetConsistencyError(msg)
            expected = ep.dataset_to_index
            for key, span in ep.videos.items():
                path = self.video_file(key, span)
                if not path.is_file():
                    msg = f"{path}: video file of episode {pos} ({key}) not found"
                    raise DatasetConsistencyError(msg)
        if expected != self.info.total_frames:
            msg = (
                f"{info_path}: total_frames: {self.info.total_frames} but the episodes "
                f"sum to {expected}"
            )
            raise DatasetConsistencyError(msg)
        rows = 0
        for path in self.data_files:
            try:
                rows += pq.read_metadata(path).num_rows
            except FileNotFoundError as err:
                msg = f"{path}: data file not found"
                raise DatasetConsistencyError(msg) from err
            except (pa.ArrowException, OSError) as err:
                msg = f"{path}: not a readable parquet file: {arrow_problem(err)}"
                raise DatasetError(msg) from err
        if rows != self.info.total_frames:
            msg = (
                f"{info_path}: total_frames: {self.info.total_frames} but the data "
                f"parquet files have {rows} rows"
            )
            raise DatasetConsistencyError(msg)
        if self.data_files:
            self._check_shapes(self.data_files[0])

    def _check_shapes(self, path: Path) -> None:
        """Each numeric feature's declared shape against the values per frame in the first
        data file (before anything is allocated by that shape)."""
        try:
            pf = open_parquet(path)
            schema = pf.schema_arrow
            for key, feat in self.info.features.items():
                if feat.is_visual or key not in schema.names:
                    continue
                typ = schema.field(key).type
                if pa.types.is_fixed_size_list(typ):
                    width = typ.list_size
                elif pa.types.is_list(typ):  # lerobot's variable lists: the first value's
                    first = pf.read_row_group(0, columns=[key]).column(0)
                    width = len(first[0]) if len(first) and first[0].is_valid else feat.shape[0]
                else:
                    width = 1
                if (width,) != feat.shape:
                    msg = (
                        f"{self.root / INFO_PATH}: features.{key}.shape: declares"
                        f" {list(feat.shape)} but {path} holds {width} value(s) per frame"
                    )
                    raise DatasetConsistencyError(msg)
        except (pa.ArrowException, OSError) as err:
            msg = f"{path}: not a readable parquet file: {arrow_problem(err)}"
            raise DatasetError(msg) from err

    # --- properties -----------------------------------------------------------
    @property
    def data_files(self) -> list[Path]:
        """The data parquet files the episodes point at, in order."""
        seen = dict.fromkeys((e.data_chunk_index, e.data_file_index) for e in self.episodes)
        return [self._inside(self.info.data_file(c, f), "data_path") for c, f in seen]

    def data_file(self, ep: EpisodeInfo) -> Path:
        """The data parquet file of episode ``ep`` (checked to be inside the dataset)."""
        return self._inside(
            self.info.data_file(ep.data_chunk_index, ep.data_file_index), "data_path"
        )

    def video_file(self, key: str, span: dict[str, float]) -> Path:
        """The video file of one episode's ``span`` of ``key`` (checked to be inside)."""
        rel = self.info.video_file(key, int(span["chunk_index"]), int(span["file_index"]))
        return self._inside(rel, "video_path")

    def _inside(self, rel: str, field_name: str) -> Path:
        """``root / rel``, or DatasetPathError naming info.json and ``field_name`` when it
        resolves (``..``, absolute, a symlink on the way) outside the dataset root."""
        path = self.root / rel
        if path not in self._contained:
            resolved = path.resolve()
            if not resolved.is_relative_to(self._real_root):
                msg = (
                    f"{self.root / INFO_PATH}: {field_name}: {rel} resolves to {resolved}, "
                    f"outside the dataset {self._real_root}"
                )
                raise DatasetPathError(msg)
            self._contained.add(path)
        return path

    @property
    def num_episodes(self) -> int:
        """Number of episodes."""
        return len(self.episodes)

    @property
    def num_frames(self) -> int:
        """Number of frames in all episodes."""
        return self.info.total_frames

    @property
    def features(self) -> dict[str, Any]:
        """The features of ``info.json`` (defaults included)."""
        return dict(self.info.features)

    @cached_property
    def metadata(self) -> dict[str, Any]:
        """``meta/dockrl.json`` as a dict (``{}`` when absent)."""
        path = self.root / SIDECAR_PATH
        if not path.exists():
            return {}
        return read_json_object(path, DatasetError)

    @cached_property
    def sidecar(self) -> Sidecar:
        """``meta/dockrl.json`` typed (:class:`~dockrl.datasets.lerobot.sidecar.Sidecar`; old
        versions migrated)."""
        action = self.info.features.get("action")
        names = list(action.names) if action is not None and action.names else None
        return Sidecar.from_dict(self.metadata, str(self.root / SIDECAR_PATH), action_names=names)

    @cached_property
    def file_records(self) -> dict[str, FileRecord] | None:
        """The sidecar's ``files`` (relative path -> size, SHA-256); None when not recorded."""
        raw = self.metadata.get("files")
        return None if raw is None else parse_records(raw, f"{self.root / SIDECAR_PATH}: files")

    def record_of(self, path: Path) -> FileRecord | None:
        """The recorded size and SHA-256 of ``path`` (a file of this dataset), else None."""
        records = self.file_records
        if records is None:
            return None
        return records.get(path.relative_to(self.root).as_posix())

    def check_data_file(self, path: Path) -> None:
        """Compare a data file with its record the first time (no-op when unrecorded)."""
        if path in self._checked:
            return
        record = self.record_of(path)
        if record is not None:
            check_file(path, record)
        self._checked.add(path)

    @cached_property
    def stats(self) -> dict[str, Stats]:
        """``meta/stats.json`` as arrays."""
        return load_stats(self.root / STATS_PATH)

    def episode_stats(self, index: int) -> dict[str, Stats]:
        """The per-episode stats stored in ``meta/episodes``."""
        self._check_index(index)
        if self._stats_cache is None or self._stats_cache[0] != index:  # variants re-ask
            self._stats_cache = (index, stats_from_row(self._rows[index], self.info.features))
        return {k: dict(v) for k, v in self._stats_cache[1].items()}

    # --- frames -----------------------------------------------------------------
    def _check_index(self, index: int) -> None:
        if not 0 <= index < self.num_episodes:
            msg = f"{self.root}: episode {index}: out of range 0..{self.num_episodes - 1}"
            raise DatasetError(msg)

    def episode(
        self, index: int, *, decode_video: bool = True, decode_images: bool = True
    ) -> Episode:
        """One episode's frames as numpy (videos decoded unless told not to).

        With ``decode_images=False`` image features (PNG in the parquet) are
        (T,) object arrays of their encoded bytes, as stored.
        """
        self._check_index(index)
        ep = self.episodes[index]
        path = self.data_file(ep)
        table = self._episode_table(path, ep)
        frames: dict[str, NDArray] = {}
        for key, feat in self.info.features.items():
            if feat.is_video:
                if decode_video:
                    src = self.source_video(index, key)
                    frames[key] = decode_frames(
                        src.path,
                        from_timestamp=src.from_timestamp,
                        num_frames=ep.length,
                        fps=self.info.fps,
                    )
                continue
            if key not in table.column_names:
                msg = f"{path}: {key}: column missing"
                raise DatasetConsistencyError(msg)
            if feat.dtype == "image" and not decode_images:
                items = table.column(key).to_pylist()
                frames[key] = np.empty(len(items), dtype=object)
                frames[key][:] = [item.get("bytes") if item else None for item in items]
                continue
            frames[key] = column_to_numpy(table.column(key), feat, f"{path}: {key}")
        return Episode(index=ep.index, tasks=list(ep.tasks), frames=frames)

    def source_video(self, index: int, key: str) -> SourceVideo:
        """Where episode ``index``'s frames of video feature ``key`` are."""
        self._check_index(index)
        span = self.episodes[index].videos[key]
        path = self.video_file(key, span)
        return SourceVideo(
            path,
            float(span["from_timestamp"]),
            float(span["to_timestamp"]),
            self.record_of(path),
        )

    def iter_video_frames(self, index: int, key: str) -> Iterator[NDArray]:
        """Episode ``index``'s frames of video feature ``key``, decoded one at a time."""
        src = self.source_video(index, key)
        return iter_frames(
            src.path,
            from_timestamp=src.from_timestamp,
            num_frames=self.episodes[index].length,
            fps=self.info.fps,
        )

    @cached_property
    def _histograms(self) -> list[dict[str, ImageHistogram]] | None:
        visual = [k for k, f in self.info.features.items() if f.is_visual]
        if not visual:
            return None
        return read_histograms(self.root / HISTOGRAMS_PATH, visual, self.num_episodes)

    def episode_histograms(self, index: int) -> dict[str, ImageHistogram] | None:
        """The exact pixel histograms of episode ``index`` stored by dockrl (None if absent)."""
        self._check_index(index)
        rows = self._histograms
        return None if rows is None else {k: h.copy() for k, h in rows[index].items()}

    def compute_histogram(self, index: int, key: str) -> ImageHistogram:
        """Episode ``index``'s pixel histogram of ``key``: stored, else decoded (streaming)."""
        stored = self.episode_histograms(index)
        if stored is not None:
            return stored[key]
        hist = ImageHistogram()
        if self.info.features[key].is_video:
            for frame in self.iter_video_frames(index, key):
                hist.add(frame)
        else:
            for frame in self.episode(index, decode_video=False).frames[key]:
                hist.add(frame)
        return hist

    def episode_table(self, index: int, columns: Sequence[str] | None = None) -> pa.Table:
        """One episode's data parquet rows in frame order, as stored (images undecoded).

        ``columns`` (default all) must be parquet columns; ``frame_index`` is
        read for the ordering whether asked for or not.
        """
        self._check_index(index)
        ep = self.episodes[index]
        path = self.data_file(ep)
        return self._episode_table(path, ep, columns)

    def _row_groups(self, path: Path) -> tuple[pq.ParquetFile, list[tuple[int, int]]] | None:
        """The file and each row group's (min, max) episode_index; None without statistics."""
        if path not in self._files:
            self.check_data_file(path)
            pf = open_parquet(path)
            leaves = [pf.schema.column(j).path for j in range(len(pf.schema))]
            col = leaves.index("episode_index") if "episode_index" in leaves else -1
            spans: list[tuple[int, int]] | None = []
            for i in range(pf.metadata.num_row_groups):
                st = pf.metadata.row_group(i).column(col).statistics if col >= 0 else None
                if st is None or not st.has_min_max or spans is None:
                    spans = None
                    break
                spans.append((int(st.min), int(st.max)))
            self._files[path] = None if spans is None else (pf, spans)
        return self._files[path]

    def _episode_table(
        self, path: Path, ep: EpisodeInfo, columns: Sequence[str] | None = None
    ) -> pa.Table:
        wanted = None if columns is None else list(dict.fromkeys([*columns, "frame_index"]))
        try:
            indexed = self._row_groups(path)
            names = (
                indexed[0].schema_arrow.names
                if indexed is not None
                else _dataset(path).schema.names
            )
            needed = dict.fromkeys([*(wanted or ()), "frame_index", "episode_index"])
            missing = [c for c in needed if c not in names]
            if missing:
                msg = f"{path}: column(s) {missing} missing"
                raise DatasetConsistencyError(msg)
            if indexed is not None:  # read only the episode's row groups
                pf, spans = indexed
                groups = [i for i, (lo, hi) in enumerate(spans) if lo <= ep.index <= hi]
                if any(spans[i] != (ep.index, ep.index) for i in groups):
                    read = (
                        None if wanted is None else list(dict.fromkeys([*wanted, "episode_index"]))
                    )
                    table = pf.read_row_groups(groups, columns=read)
                    table = table.filter(pc.equal(table.column("episode_index"), ep.index))
                    if wanted is not None:
                        table = table.select(wanted)
                else:
                    table = pf.read_row_groups(groups, columns=wanted)
            else:
                table = _dataset(path).to_table(
                    columns=wanted, filter=pads.field("episode_index") == ep.index
                )
        except FileNotFoundError as err:
            msg = f"{path}: data file not found"
            raise DatasetError(msg) from err
        except (pa.ArrowException, OSError) as err:
            msg = f"{path}: not a readable parquet file: {arrow_problem(err)}"
            raise DatasetError(msg) from err
        if table.num_rows != ep.length:
            msg = (
                f"{path}: episode {ep.index}: {table.num_rows} rows but meta/episodes "
                f"says length {ep.length}"
            )
            raise DatasetConsistencyError(msg)
        frame_index = table.column("frame_index").to_numpy()
        if np.all(np.diff(frame_index) > 0):
            return table
        order = np.argsort(frame_index, kind="stable")
        return table.take(pa.array(order))

    def iter_episodes(self, *, decode_video: bool = True) -> Iterator[Episode]:
        """Every episode in order."""
        for i in range(self.num_episodes):
            yield self.episode(i, decode_video=decode_video)

    def table(self, columns: Sequence[str] | None = None) -> pa.Table:
        """All data parquet rows (no video), optionally only some columns."""
        tables = []
        for path in self.data_files:
            self.check_data_file(path)
            tables.append(read_parquet(path, columns=list(columns) if columns else None))
        return pa.concat_tables(tables)

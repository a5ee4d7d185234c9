"""``meta/info.json`` of a LeRobot v3.0 dataset as typed dataclasses.

:class:`Feature` is one entry of ``info["features"]`` (dtype, shape, names and,
for video features, the ``info`` block with ``video.height`` ... ``has_audio``);
:class:`DatasetInfo` is the whole file. Both round-trip through
``to_dict`` / ``from_dict`` to exactly the JSON lerobot 0.4.4 writes.
:func:`load_info` reads and validates ``meta/info.json`` of a dataset root and
raises :class:`~dockrl.errors.DatasetVersionError` for anything but v3.0.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import Any

from dockrl.errors import DatasetError, DatasetPathError, DatasetVersionError, FeatureError
from dockrl.io.jsonio import read_json, write_json

CODEBASE_VERSION = "v3.0"
INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
SIDECAR_PATH = "meta/dockrl.json"
#: Exact per-episode pixel histograms of the image/video features (dockrl only).
HISTOGRAMS_PATH = "meta/dockrl_histograms.parquet"
EPISODES_DIR = "meta/episodes"
DEFAULT_DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
DEFAULT_VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
DEFAULT_EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
DEFAULT_CHUNKS_SIZE = 1000
DEFAULT_DATA_FILE_SIZE_IN_MB = 100
DEFAULT_VIDEO_FILE_SIZE_IN_MB = 200

#: dtypes a non-visual feature may have (numpy names, as lerobot).
NUMERIC_DTYPES = frozenset(
    {"float16", "float32", "float64", "int8", "int16", "int32", "int64", "uint8", "bool"}
)
VISUAL_DTYPES = frozenset({"image", "video"})

#: The columns the writer fills for every frame, in lerobot's order.
DEFAULT_FEATURE_NAMES = ("timestamp", "frame_index", "episode_index", "index", "task_index")


def _json_number(value: Any) -> Any:
    """Ints stay ints (lerobot writes ``"video.fps": 2``).

    >>> _json_number(2.0), _json_number(2.5)
    (2, 2.5)
    """
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


@dataclass(frozen=True)
class Feature:
    """One feature of a dataset: ``dtype``, ``shape``, ``names`` and video ``info``.

    >>> Feature("float32", (3,), ["d", "phi", "alpha"]).to_dict()["shape"]
    [3]
    >>> Feature.from_dict({"dtype": "int64", "shape": [1], "names": None}).is_visual
    False
    """

    dtype: str
    shape: tuple[int, ...]
    names: list[str] | None = None
    info: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "shape", tuple(int(s) for s in self.shape))
        if self.dtype not in NUMERIC_DTYPES | VISUAL_DTYPES:
            msg = f"dtype: {self.dtype!r} is not one of {sorted(NUMERIC_DTYPES | VISUAL_DTYPES)}"
            raise FeatureError(msg)
        if self.is_visual and (len(self.shape) != 3 or self.shape[2] != 3):
            msg = f"shape: {self.dtype} features need shape [H, W, 3], got {list(self.shape)}"
            raise FeatureError(msg)
        if not self.is_visual and len(self.shape) != 1:
            msg = f"shape: numeric features need a 1-d shape [n], got {list(self.shape)}"
            raise FeatureError(msg)
        if any(s <= 0 for s in self.shape):
            msg = f"shape: sizes must be positive, got {list(self.shape)}"
            raise FeatureError(msg)

    @property
    def is_visual(self) -> bool:
        """True for ``image`` and ``video`` features."""
        return self.dtype in VISUAL_DTYPES

    @property
    def is_video(self) -> bool:
        """True for ``video`` features (stored as MP4, not in the parquet)."""
        return self.dtype == "video"

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of this feature in ``info.json``."""
        out: dict[str, Any] = {
            "dtype": self.dtype,
            "shape": list(self.shape),
            "names": None if self.names is None else list(self.names),
        }
        if self.info is not None:
            out["info"] = {k: _json_number(v) for k, v in self.info.items()}
        return out

    @classmethod
    def from_dict(cls, data: Any, *, where: str = "feature") -> Feature:
        """Parse one feature; errors name ``where`` (e.g. ``path: features.x``)."""
        if not isinstance(data, dict):
            msg = f"{where}: expected an object, got {type(data).__name__}"
            raise FeatureError(msg)
        try:
            dtype = data["dtype"]
            shape = data["shape"]
        except KeyError as err:
            msg = f"{where}: missing key {err.args[0]!r}"
            raise FeatureError(msg) from err
        names = data.get("names")
        if isinstance(names, dict):  # lerobot allows {"motors": [...]}; flatten
            flat: list[str] = []
            for value in names.values():
                flat.extend(str(v) for v in value)
            names = flat
        if not isinstance(shape, list | tuple) or not all(isinstance(s, int) for s in shape):
            msg = f"{where}.shape: expected a list of ints, got {shape!r}"
            raise FeatureError(msg)
        try:
            return cls(str(dtype), tuple(shape), names, data.get("info"))
        except FeatureError as err:
            msg = f"{where}.{err}"
            raise FeatureError(msg) from err


def default_features() -> dict[str, Feature]:
    """The five columns every lerobot frame has.

    >>> list(default_features())
    ['timestamp', 'frame_index', 'episode_index', 'index', 'task_index']
    """
    return {
        "timestamp": Feature("float32", (1,)),
        "frame_index": Feature("int64", (1,)),
        "episode_index": Feature("int64", (1,)),
        "index": Feature("int64", (1,)),
        "task_index": Feature("int64", (1,)),
    }


@dataclass
class DatasetInfo:
    """The whole ``meta/info.json``; ``features`` include the default columns."""

    fps: int
    features: dict[str, Feature]
    robot_type: str | None = None
    codebase_version: str = CODEBASE_VERSION
    total_episodes: int = 0
    total_frames: int = 0
    total_tasks: int = 0
    chunks_size: int = DEFAULT_CHUNKS_SIZE
    data_files_size_in_mb: float = DEFAULT_DATA_FILE_SIZE_IN_MB
    video_files_size_in_mb: float = DEFAULT_VIDEO_FILE_SIZE_IN_MB
    data_path: str = DEFAULT_DATA_PATH
    video_path: str | None = DEFAULT_VIDEO_PATH
    splits: dict[str, str] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def video_keys(self) -> list[str]:
        """Names of the video features."""
        return [k for k, f in self.features.items() if f.dtype == "video"]

    @property
    def image_keys(self) -> list[str]:
        """Names of the image (PNG in parquet) features."""
        return [k for k, f in self.features.items() if f.dtype == "image"]

    def data_file(self, chunk_index: int, file_index: int) -> str:
        """Relative path of a data parquet file.

        >>> DatasetInfo(fps=10, features={}).data_file(0, 3)
        'data/chunk-000/file-003.parquet'
        """
        return self.data_path.format(chunk_index=chunk_index, file_index=file_index)

    def video_file(self, video_key: str, chunk_index: int, file_index: int) -> str:
        """Relative path of a video file."""
        template = self.video_path or DEFAULT_VIDEO_PATH
        return template.format(video_key=video_key, chunk_index=chunk_index, file_index=file_index)

    def to_dict(self) -> dict[str, Any]:
        """The JSON object, keys in lerobot's order."""
        out: dict[str, Any] = {
            "codebase_version": self.codebase_version,
            "robot_type": self.robot_type,
            "total_episodes": self.total_episodes,
            "total_frames": self.total_frames,
            "total_tasks": self.total_tasks,
            "chunks_size": self.chunks_size,
            "data_files_size_in_mb": _json_number(self.data_files_size_in_mb),
            "video_files_size_in_mb": _json_number(self.video_files_size_in_mb),
            "fps": self.fps,
            "splits": dict(self.splits),
            "data_path": self.data_path,
            "video_path": self.video_path if self.video_keys else None,
            "features": {k: f.to_dict() for k, f in self.features.items()},
        }
        out.update(self.extra)
        return out

    @classmethod
    def from_dict(cls, data: Any, *, where: str = INFO_PATH) -> DatasetInfo:
        """Parse and validate; errors name ``where`` and the field."""
        if not isinstance(data, dict):
            msg = f"{where}: expected a JSON object"
            raise DatasetError(msg)
        _check_version(data.get("codebase_version"), where)
        raw_features = data.get("features")
        if not isinstance(raw_features, dict) or not raw_features:
            msg = f"{where}: features: expected a non-empty object"
            raise DatasetError(msg)
        features = {
            str(k): Feature.from_dict(v, where=f"{where}: features.{k}")
            for k, v in raw_features.items()
        }
        try:
            info = cls(
                fps=_int_field(data, "fps", where),
                features=features,
                robot_type=data.get("robot_type"),
                total_episodes=_int_field(data, "total_episodes", where),
                total_frames=_int_field(data, "total_frames", where),
                total_tasks=_int_field(data, "total_tasks", where),
                chunks_size=_int_field(data, "chunks_size", where, DEFAULT_CHUNKS_SIZE),
                data_files_size_in_mb=float(
                    data.get("data_files_size_in_mb", DEFAULT_DATA_FILE_SIZE_IN_MB)
                ),
                video_files_size_in_mb=float(
                    data.get("video_files_size_in_mb", DEFAULT_VIDEO_FILE_SIZE_IN_MB)
                ),
                data_path=str(data.get("data_path", DEFAULT_DATA_PATH)),
                video_path=data.get("video_path"),
                splits=dict(data.get("splits") or {}),
                extra={k: v for k, v in data.items() if k not in _INFO_KEYS},
            )
        except (TypeError, ValueError) as err:
            msg = f"{where}: {err}"
            raise DatasetError(msg) from err
        if info.fps <= 0:
            msg = f"{where}: fps: must be positive, got {info.fps}"
            raise DatasetError(msg)
        if info.video_keys and not info.video_path:
            msg = f"{where}: video_path: missing but there are video features"
            raise DatasetError(msg)
        check_template(info.data_path, "data_path", where)
        if info.video_path is not None:
            check_template(str(info.video_path), "video_path", where)
        return info


#: The keys of ``info.json`` :class:`DatasetInfo` reads (others are kept in ``extra``).
_INFO_KEYS = frozenset(
    {
        "codebase_version",
        "robot_type",
        "total_episodes",
        "total_frames",
        "total_tasks",
        "chunks_size",
        "data_files_size_in_mb",
        "video_files_size_in_mb",
        "fps",
        "splits",
        "data_path",
        "video_path",
        "features",
    }
)


def check_template(template: str, field_name: str, where: str) -> None:
    """Refuse a path template that is absolute, climbs out with ``..`` or does not
    format with ``video_key``, ``chunk_index``, ``file_index`` (DatasetPathError /
    DatasetError naming ``where`` and ``field_name``). Symlinks are the reader's check.
    """
    try:
        sample = template.format(video_key="key", chunk_index=0, file_index=0)
    except (KeyError, IndexError, ValueError) as err:
        msg = f"{where}: {field_name}: {template!r} is not a path template ({err!r})"
        raise DatasetError(msg) from err
    path = PurePosixPath(sample.replace("\\", "/"))
    if path.is_absolute() or PureWindowsPath(sample).drive:
        msg = f"{where}: {field_name}: {template!r} is absolute (must be inside the dataset)"
        raise DatasetPathError(msg)
    if ".." in path.parts:
        msg = f"{where}: {field_name}: {template!r} climbs out of the dataset with '..'"
        raise DatasetPathError(msg)


def _check_version(version: Any, where: str) -> None:
    if version != CODEBASE_VERSION:
        hint = " (convert it with lerobot's v2.1 -> v3.0 script)"
        hint = hint if isinstance(version, str) and version.startswith("v2") else ""
        msg = f"{where}: codebase_version: {version!r} is not {CODEBASE_VERSION!r}{hint}"
        raise DatasetVersionError(msg)


def _int_field(data: dict[str, Any], key: str, where: str, default: int | None = None) -> int:
    value = data.get(key, default)
    if isinstance(value, float) and value.is_integer():
        value = int(value)  # some hub datasets store "fps": 30.0
    if isinstance(value, bool) or not isinstance(value, int):
        msg = f"{where}: {key}: expected an integer, got {value!r}"
        raise DatasetError(msg)
    return value


def load_info(root: str | Path) -> DatasetInfo:
    """Read ``root/meta/info.json``; one-line errors name the file and field."""
    path = Path(root) / INFO_PATH
    data = read_json(path, DatasetError, "info file", hint=f"is {root} a LeRobot dataset?")
    return DatasetInfo.from_dict(data, where=str(path))


def write_info(info: DatasetInfo, root: str | Path) -> Path:
    """Write ``root/meta/info.json`` (indent 4, as lerobot)."""
    path = Path(root) / INFO_PATH
    write_json(path, info.to_dict(), indent=4, ensure_ascii=False)
    return path

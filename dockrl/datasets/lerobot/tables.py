"""Arrow schemas and parquet tables of the LeRobot v3.0 format.

- data parquet: one column per non-video feature; shape (1,) features are
  scalar columns, shape (n,) ``fixed_size_list<n>``, images lerobot's
  ``struct<bytes: binary, path: string>`` holding PNG bytes; the schema
  carries the ``huggingface`` metadata ``datasets`` reads.
- ``meta/tasks.parquet``: a ``task_index`` column and the task text as the
  *pandas index* (column ``__index_level_0__`` + ``pandas`` schema metadata
  written by hand, so pandas is not needed here).
- ``meta/episodes/...parquet``: one row per episode with indices, video
  timestamps and the flattened ``stats/<feature>/<stat>`` columns.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.parquet as pq

from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.stats import QUANTILES, STAT_NAMES, ImageHistogram
from dockrl.datasets.recordings.limits import Limits, encoded_image_size
from dockrl.errors import DatasetConsistencyError, DatasetError, FeatureError

NDArray = npt.NDArray[Any]

IMAGE_TYPE = pa.struct([("bytes", pa.binary()), ("path", pa.string())])
TASK_INDEX_COLUMN = "__index_level_0__"


def scalar_type(dtype: str) -> pa.DataType:
    """Arrow type of one element of a numeric feature.

    >>> scalar_type("float32"), scalar_type("bool")
    (DataType(float), DataType(bool))
    """
    return pa.from_numpy_dtype(np.dtype(dtype))


def arrow_type(feature: Feature) -> pa.DataType:
    """Arrow column type of a feature in the data parquet (video: not stored).

    >>> arrow_type(Feature("int64", (1,)))
    DataType(int64)
    >>> arrow_type(Feature("float32", (3,)))
    FixedSizeListType(fixed_size_list<item: float>[3])
    """
    if feature.dtype == "image":
        return IMAGE_TYPE
    if feature.dtype == "video":
        msg = "video features have no parquet column"
        raise FeatureError(msg)
    if feature.shape == (1,):
        return scalar_type(feature.dtype)
    return pa.list_(scalar_type(feature.dtype), feature.shape[0])


def hf_feature(feature: Feature) -> dict[str, Any]:
    """The ``datasets`` feature JSON lerobot stores in the parquet metadata.

    >>> hf_feature(Feature("float32", (2,)))["_type"]
    'List'
    """
    if feature.dtype == "image":
        return {"_type": "Image"}
    value = {"dtype": feature.dtype, "_type": "Value"}
    if feature.shape == (1,):
        return value
    return {"feature": value, "length": feature.shape[0], "_type": "List"}


def data_schema(features: Mapping[str, Feature]) -> pa.Schema:
    """Schema of the data parquet (video features left out)."""
    stored = {k: f for k, f in features.items() if not f.is_video}
    hf = {"info": {"features": {k: hf_feature(f) for k, f in stored.items()}}}
    fields = [pa.field(k, arrow_type(f)) for k, f in stored.items()]
    return pa.schema(fields, metadata={"huggingface": json.dumps(hf)})


def encode_png(image: NDArray) -> bytes:
    """PNG bytes of an (H, W, 3) uint8 RGB image."""
    import cv2

    # zlib level 1 with the default strategy: as fast as OpenCV's default
    # (RLE) and several times smaller on camera-like images.
    params = [cv2.IMWRITE_PNG_COMPRESSION, 1]
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(image[..., ::-1]), params)
    if not ok:  # pragma: no cover - OpenCV failure
        msg = "PNG encoding failed"
        raise FeatureError(msg)
    return bytes(buf.tobytes())


def decode_png(
    data: bytes, where: str, shape: tuple[int, ...] | None = None
) -> npt.NDArray[np.uint8]:
    """(H, W, 3) uint8 RGB from PNG (or any OpenCV-readable) bytes.

    The width and height the PNG / JPEG header declares are checked first,
    before OpenCV allocates anything: against the feature's ``shape`` when
    given, and against the pixel cap
    (:data:`~dockrl.datasets.recordings.limits.DEFAULT_MAX_IMAGE_MEGAPIXELS`).
    """
    import cv2

    size = encoded_image_size(data)
    if size is not None:
        width, height = size
        if shape is not None and (height, width) != tuple(shape[:2]):
            msg = (
                f"{where}: image of {width}x{height} pixels, but the feature's shape"
                f" is {list(shape)}"
            )
            raise DatasetError(msg)
        if width * height > Limits().max_image_pixels:
            cap = Limits().max_image_megapixels
            msg = f"{where}: image of {width}x{height} pixels: over the limit of {cap:g} megapixels"
            raise DatasetError(msg)
    img = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        msg = f"{where}: image bytes cannot be decoded"
        raise DatasetError(msg)
    return np.ascontiguousarray(img[..., ::-1])


def column_array(values: Sequence[Any] | NDArray, feature: Feature) -> pa.Array:
    """Arrow array of one feature's per-frame values (images: PNG bytes)."""
    typ = arrow_type(feature)
    if feature.dtype == "image":
        return pa.array(
            [{"bytes": b, "path": f"frame-{i:06d}.png"} for i, b in enumerate(values)], type=typ
        )
    arr = np.asarray(values, dtype=np.dtype(feature.dtype))
    if feature.shape == (1,):
        return pa.array(arr.reshape(-1), type=typ)
    flat = pa.array(arr.reshape(-1), type=scalar_type(feature.dtype))
    return pa.FixedSizeListArray.from_arrays(flat, feature.shape[0])


def column_to_numpy(column: pa.ChunkedArray | pa.Array, feature: Feature, where: str) -> NDArray:
    """A parquet column as (T, *shape) numpy (images decoded to uint8 RGB)."""
    if isinstance(column, pa.ChunkedArray):
        column = column.combine_chunks()
    n = len(column)
    if feature.dtype == "image":
        images = []
        for i, item in enumerate(column.to_pylist()):
            data = item.get("bytes") if isinstance(item, dict) else None
            if data is None:
                msg = f"{where}: row {i}: image has no embedded bytes"
                raise DatasetError(msg)
            images.append(decode_png(data, f"{where}: row {i}", feature.shape))
        if not images:
            return np.zeros((0, *feature.shape), dtype=np.uint8)
        return np.stack(images)
    dtype = np.dtype(feature.dtype)
    if pa.types.is_fixed_size_list(column.type) or pa.types.is_list(column.type):
        flat = column.flatten().to_numpy(zero_copy_only=False)
        width = len(flat) // n if n else feature.shape[0]
        return np.asarray(flat, dtype=dtype).reshape(n, width)
    return np.asarray(column.to_numpy(zero_copy_only=False), dtype=dtype).reshape(n, 1)


# --- meta/tasks.parquet -----------------------------------------------------
def _tasks_pandas_metadata() -> bytes:
    meta = {
        "index_columns": [TASK_INDEX_COLUMN],
        "column_indexes": [
            {
                "name": None,
                "field_name": None,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": {"encoding": "UTF-8"},
            }
        ],
        "columns": [
            {
                "name": "task_index",
                "field_name": "task_index",
                "pandas_type": "int64",
                "numpy_type": "int64",
                "metadata": None,
            },
            {
                "name": None,
                "field_name": TASK_INDEX_COLUMN,
                "pandas_type": "unicode",
                "numpy_type": "object",
                "metadata": None,
            },
        ],
        "attributes": {},
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }
    return json.dumps(meta).encode()


def write_tasks(tasks: Sequence[str], path: str | Path) -> Path:
    """Write ``meta/tasks.parquet`` (task text as the pandas index)."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    schema = pa.schema(
        [pa.field("task_index", pa.int64()), pa.field(TASK_INDEX_COLUMN, pa.string())],
        metadata={"pandas": _tasks_pandas_metadata()},
    )
    table = pa.table(
        {"task_index": list(range(len(tasks))), TASK_INDEX_COLUMN: list(tasks)}, schema=schema
    )
    pq.write_table(table, out, **WRITE_OPTIONS)
    return out


def read_tasks(path: str | Path) -> list[str]:
    """Task texts ordered by ``task_index``; errors name the file."""
    p = Path(path)
    table = read_parquet(p)
    meta = table.schema.metadata or {}
    index_col = None
    if b"pandas" in meta:
        try:
            index_cols = json.loads(meta[b"pandas"])["index_columns"]
            index_col = next(c for c in index_cols if isinstance(c, str))
        except (KeyError, ValueError, StopIteration):
            index_col = None
    if index_col is None:
        index_col = next((c for c in ("task", TASK_INDEX_COLUMN) if c in table.column_names), None)
    if index_col is None or "task_index" not in table.column_names:
        msg = f"{p}: task_index/task: no task text column (pandas index) found"
        raise DatasetError(msg)
    indices = table.column("task_index").to_pylist()
    texts = table.column(index_col).to_pylist()
    if sorted(indices) != list(range(len(indices))):
        msg = f"{p}: task_index: expected 0..{len(indices) - 1}, got {indices}"
        raise DatasetConsistencyError(msg)
    ordered = [""] * len(indices)
    for i, text in zip(indices, texts, strict=True):
        ordered[i] = str(text)
    return ordered


#: Keyword arguments of every parquet file dockrl writes: a CRC32 in each page header,
#: so a flipped byte in a page is an error on reading rather than a changed value.
WRITE_OPTIONS: dict[str, Any] = {"write_page_checksum": True}
#: Keyword arguments of every parquet read: pages that carry a CRC32 are checked
#: (files without them, e.g. written by lerobot, read as before).
READ_OPTIONS: dict[str, Any] = {"page_checksum_verification": True}


def arrow_problem(err: BaseException) -> str:
    """An Arrow / parquet error on one line (Arrow's messages may span several).

    >>> arrow_problem(OSError("Couldn't deserialize thrift\\nDeserializing page header failed."))
    "Couldn't deserialize thrift; Deserializing page header failed."
    """
    return "; ".join(line.strip() for line in str(err).splitlines() if line.strip())


def open_parquet(path: Path) -> pq.ParquetFile:
    """``pq.ParquetFile`` with the page checksums verified (:data:`READ_OPTIONS`)."""
    return pq.ParquetFile(path, **READ_OPTIONS)


def read_parquet(path: Path, **kwargs: Any) -> pa.Table:
    """``pq.read_table`` (page checksums verified) with one-line errors naming the file."""
    try:
        return pq.read_table(path, **READ_OPTIONS, **kwargs)
    except FileNotFoundError as err:
        msg = f"{path}: file not found"
        raise DatasetError(msg) from err
    except (pa.ArrowException, OSError) as err:
        msg = f"{path}: not a readable parquet file: {arrow_problem(err)}"
        raise DatasetError(msg) from err


# --- meta/episodes/*.parquet ------------------------------------------------
def _stats_types(feature: Feature) -> dict[str, pa.DataType]:
    """Arrow types of the stats columns of one feature (as lerobot 0.4.4)."""
    if feature.is_visual:
        nested = pa.list_(pa.list_(pa.list_(pa.float64())))
        return {s: (pa.list_(pa.int64()) if s == "count" else nested) for s in STAT_NAMES}
    elem = scalar_type(feature.dtype)
    if pa.types.is_floating(elem):
        minmax: pa.DataType = pa.float64()
    elif pa.types.is_boolean(elem):
        minmax = pa.bool_()
    else:
        minmax = pa.int64()
    out = {"min": pa.list_(minmax), "max": pa.list_(minmax)}
    out.update({s: pa.list_(pa.float64()) for s in ("mean", "std")})
    out["count"] = pa.list_(pa.int64())
    out.update({s: pa.list_(pa.float64()) for s in QUANTILES})
    return out


def episodes_schema(features: Mapping[str, Feature]) -> pa.Schema:
    """Schema of ``meta/episodes`` files: indices, video spans, stats."""
    fields: list[pa.Field] = [
        pa.field("episode_index", pa.int64()),
        pa.field("tasks", pa.list_(pa.string())),
        pa.field("length", pa.int64()),
        pa.field("data/chunk_index", pa.int64()),
        pa.field("data/file_index", pa.int64()),
        pa.field("dataset_from_index", pa.int64()),
        pa.field("dataset_to_index", pa.int64()),
    ]
    for key, feature in features.items():
        if feature.is_video:
            fields += [
                pa.field(f"videos/{key}/chunk_index", pa.int64()),
                pa.field(f"videos/{key}/file_index", pa.int64()),
                pa.field(f"videos/{key}/from_timestamp", pa.float64()),
                pa.field(f"videos/{key}/to_timestamp", pa.float64()),
            ]
    for key, feature in features.items():
        for stat, typ in _stats_types(feature).items():
            fields.append(pa.field(f"stats/{key}/{stat}", typ))
    fields += [
        pa.field("meta/episodes/chunk_index", pa.int64()),
        pa.field("meta/episodes/file_index", pa.int64()),
    ]
    return pa.schema(fields)


def episode_row(
    base: Mapping[str, Any], stats: Mapping[str, Mapping[str, NDArray]]
) -> dict[str, Any]:
    """Flatten one episode's indices and stats into a row of the schema."""
    row = dict(base)
    for key, feats in stats.items():
        for stat, value in feats.items():
            row[f"stats/{key}/{stat}"] = np.asarray(value).tolist()
    return row


def write_episodes(
    rows: Sequence[Mapping[str, Any]], features: Mapping[str, Feature], path: str | Path
) -> Path:
    """Write one ``meta/episodes`` parquet file."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    schema = episodes_schema(features)
    table = pa.Table.from_pylist([dict(r) for r in rows], schema=schema)
    pq.write_table(table, out, **WRITE_OPTIONS)
    return out


def stats_from_row(row: Mapping[str, Any], features: Mapping[str, Feature]) -> dict[str, Any]:
    """Per-feature stats dict (arrays) back from a flattened episodes row."""
    out: dict[str, dict[str, NDArray]] = {}
    for key in features:
        feats = {
            s: np.asarray(row[f"stats/{key}/{s}"])
            for s in STAT_NAMES
            if row.get(f"stats/{key}/{s}") is not None
        }
        if feats:
            out[key] = feats
    return out


# --- meta/dockrl_histograms.parquet ---------------------------------------------
def write_histograms(
    rows: Sequence[Mapping[str, ImageHistogram]], keys: Sequence[str], path: str | Path
) -> Path:
    """Write every episode's exact pixel histogram per camera (row i = episode i).

    Columns ``episode_index`` and, per camera key, ``<key>/counts`` (C x 256
    int64, row-major) and ``<key>/frames``. lerobot ignores the file; dockrl
    merges statistics from it exactly (dataset quantiles of pixels) without
    decoding video.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    columns: dict[str, Any] = {"episode_index": pa.array(range(len(rows)), type=pa.int64())}
    for key in keys:
        columns[f"{key}/counts"] = pa.array(
            [r[key].counts.reshape(-1) for r in rows], type=pa.list_(pa.int64())
        )
        columns[f"{key}/frames"] = pa.array([r[key].frames for r in rows], type=pa.int64())
    pq.write_table(pa.table(columns), out, **WRITE_OPTIONS)
    return out


def read_histograms(
    path: str | Path, keys: Sequence[str], n_episodes: int
) -> list[dict[str, ImageHistogram]] | None:
    """The rows :func:`write_histograms` wrote; None when the file is absent.

    A file that does not cover exactly ``n_episodes`` episodes and ``keys``
    is a :class:`~dockrl.errors.DatasetConsistencyError` naming it.
    """
    p = Path(path)
    if not p.exists():
        return None
    table = read_parquet(p)
    missing = [f"{k}/counts" for k in keys if f"{k}/counts" not in table.column_names]
    if missing or table.num_rows != n_episodes:
        msg = (
            f"{p}: expected {n_episodes} episodes x {list(keys)}, got {table.num_rows} rows"
            f" (missing {missing})"
        )
        raise DatasetConsistencyError(msg)
    order = np.argsort(table.column("episode_index").to_numpy())
    if not np.array_equal(table.column("episode_index").to_numpy()[order], np.arange(n_episodes)):
        msg = f"{p}: episode_index: expected 0..{n_episodes - 1}"
        raise DatasetConsistencyError(msg)
    out: list[dict[str, ImageHistogram]] = [{} for _ in range(n_episodes)]
    for key in keys:
        counts = table.column(f"{key}/counts").to_pylist()
        frames = table.column(f"{key}/frames").to_pylist()
        for row, i in enumerate(order):
            arr = np.asarray(counts[i], dtype=np.int64)
            if arr.size % 256:
                msg = f"{p}: {key}/counts: episode {row}: {arr.size} values, not C x 256"
                raise DatasetConsistencyError(msg)
            out[row][key] = ImageHistogram.from_counts(arr.reshape(-1, 256), int(frames[i]))
    return out

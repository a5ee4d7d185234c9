"""Arrow schemas / parquet tables compared with what lerobot 0.4.4 writes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from dockrl.datasets.lerobot.info import Feature, load_info
from dockrl.datasets.lerobot.tables import (
    column_array,
    column_to_numpy,
    data_schema,
    decode_png,
    encode_png,
    episodes_schema,
    read_parquet,
    read_tasks,
    write_tasks,
)
from dockrl.errors import DatasetConsistencyError, DatasetError, FeatureError

LEROBOT = Path(__file__).resolve().parents[2] / "fixtures" / "lerobot-0.4.4-written"


@pytest.mark.parametrize("mode", ["video", "image"])
def test_data_schema_equals_lerobots(mode: str) -> None:
    info = load_info(LEROBOT / mode)
    theirs = pq.read_schema(LEROBOT / mode / "data/chunk-000/file-000.parquet")
    ours = data_schema(info.features)
    assert ours.equals(theirs, check_metadata=False)
    hf_ours = json.loads(ours.metadata[b"huggingface"])["info"]["features"]
    hf_theirs = json.loads(theirs.metadata[b"huggingface"])["info"]["features"]
    assert hf_ours == hf_theirs


@pytest.mark.parametrize("mode", ["video", "image"])
def test_episodes_schema_equals_lerobots(mode: str) -> None:
    info = load_info(LEROBOT / mode)
    theirs = pq.read_schema(LEROBOT / mode / "meta/episodes/chunk-000/file-000.parquet")
    ours = episodes_schema(info.features)
    assert ours.names == theirs.names
    assert ours.equals(theirs, check_metadata=False)


def test_tasks_round_trip_with_pandas_index_metadata(tmp_path: Path) -> None:
    path = write_tasks(["b task", "a task"], tmp_path / "tasks.parquet")
    assert read_tasks(path) == ["b task", "a task"]
    meta = json.loads(pq.read_schema(path).metadata[b"pandas"])
    theirs = json.loads(pq.read_schema(LEROBOT / "video/meta/tasks.parquet").metadata[b"pandas"])
    assert meta["index_columns"] == theirs["index_columns"] == ["__index_level_0__"]
    assert [c["field_name"] for c in meta["columns"]] == [
        c["field_name"] for c in theirs["columns"]
    ]
    assert read_tasks(LEROBOT / "video/meta/tasks.parquet") == [
        "dock forward",
        "dock forward from the left",
    ]


def test_tasks_errors(tmp_path: Path) -> None:
    pq.write_table(pa.table({"task_index": [0]}), tmp_path / "t.parquet")
    with pytest.raises(DatasetError, match=r"t\.parquet: task_index/task: no task text column"):
        read_tasks(tmp_path / "t.parquet")
    pq.write_table(pa.table({"task_index": [0, 2], "task": ["a", "b"]}), tmp_path / "g.parquet")
    with pytest.raises(DatasetConsistencyError, match=r"g\.parquet: task_index: expected 0\.\.1"):
        read_tasks(tmp_path / "g.parquet")
    with pytest.raises(DatasetError, match=r"none\.parquet: file not found"):
        read_tasks(tmp_path / "none.parquet")
    (tmp_path / "junk.parquet").write_bytes(b"PAR1 junk")
    with pytest.raises(DatasetError, match=r"junk\.parquet: not a readable parquet file"):
        read_parquet(tmp_path / "junk.parquet")


@pytest.mark.parametrize(
    ("feature", "values"),
    [
        (Feature("int64", (1,)), np.array([[1], [2], [3]], np.int64)),
        (Feature("bool", (1,)), np.array([[True], [False], [True]])),
        (Feature("float32", (2,)), np.array([[1, 2], [3, 4], [5, 6]], np.float32)),
    ],
)
def test_columns_round_trip_with_shape_t_by_n(feature: Feature, values: np.ndarray) -> None:
    arr = column_array(list(values), feature)
    back = column_to_numpy(arr, feature, "x")
    assert back.dtype == values.dtype
    np.testing.assert_array_equal(back, values)


def test_png_images_round_trip_exactly() -> None:
    img = np.random.default_rng(0).integers(0, 256, (5, 7, 3), dtype=np.uint8)
    feat = Feature("image", (5, 7, 3))
    arr = column_array([encode_png(img)], feat)
    assert arr.type == pa.struct([("bytes", pa.binary()), ("path", pa.string())])
    np.testing.assert_array_equal(column_to_numpy(arr, feat, "x")[0], img)
    with pytest.raises(DatasetError, match=r"where: image bytes cannot be decoded"):
        decode_png(b"nope", "where")
    empty = pa.array([{"bytes": None, "path": "a.png"}], type=arr.type)
    with pytest.raises(DatasetError, match=r"f: row 0: image has no embedded bytes"):
        column_to_numpy(empty, feat, "f")


def test_video_has_no_column() -> None:
    with pytest.raises(FeatureError, match="video features have no parquet column"):
        column_array([], Feature("video", (4, 4, 3)))


def test_histograms_round_trip_and_consistency(tmp_path: Path) -> None:
    from dockrl.datasets.lerobot.stats import ImageHistogram
    from dockrl.datasets.lerobot.tables import read_histograms, write_histograms
    from dockrl.errors import DatasetConsistencyError

    rows = []
    for e in range(3):
        h = ImageHistogram()
        h.add(np.full((4, 4, 3), 10 * e, np.uint8))
        rows.append({"cam": h})
    path = write_histograms(rows, ["cam"], tmp_path / "h.parquet")
    back = read_histograms(path, ["cam"], 3)
    assert back is not None
    for want, got in zip(rows, back, strict=True):
        np.testing.assert_array_equal(got["cam"].counts, want["cam"].counts)
        assert got["cam"].frames == 1
    assert read_histograms(tmp_path / "absent.parquet", ["cam"], 3) is None
    with pytest.raises(DatasetConsistencyError, match=r"h\.parquet: expected 4 episodes"):
        read_histograms(path, ["cam"], 4)
    with pytest.raises(DatasetConsistencyError, match=r"missing \['other/counts'\]"):
        read_histograms(path, ["other"], 3)

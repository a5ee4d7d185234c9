"""DatasetWriter: lerobot-identical layout, stats, roll-over, atomicity, errors."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.stats import QUANTILES
from dockrl.datasets.lerobot.writer import DatasetWriter, write_dataset
from dockrl.errors import DatasetError, FeatureError, OutputExistsError
from tests.datasets.format_support import (
    fixture_features,
    fixture_frame,
    write_fixture_like,
)
from tests.pipeline.stages.discretize_support import tree_hashes

LEROBOT = Path(__file__).resolve().parents[2] / "fixtures" / "lerobot-0.4.4-written"
SMALL = {"observation.state": Feature("float32", (2,)), "action": Feature("int64", (1,))}


def _frame(k: int) -> dict[str, object]:
    return {"observation.state": [k, -k], "action": [k % 3]}


@pytest.mark.parametrize("mode", ["video", "image"])
def test_layout_and_metadata_equal_lerobots(tmp_path: Path, mode: str) -> None:
    root = write_fixture_like(tmp_path / "ds", visual=mode)
    ours = json.loads((root / "meta/info.json").read_text())
    theirs = json.loads((LEROBOT / mode / "meta/info.json").read_text())
    assert ours == theirs
    for rel in ("meta/episodes/chunk-000/file-000.parquet", "data/chunk-000/file-000.parquet"):
        assert pq.read_schema(root / rel).equals(pq.read_schema(LEROBOT / mode / rel))
    episodes = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    lerobot_eps = pq.read_table(LEROBOT / mode / "meta/episodes/chunk-000/file-000.parquet")
    for key in ("episode_index", "length", "dataset_from_index", "dataset_to_index", "tasks"):
        assert [e[key] for e in episodes] == lerobot_eps.column(key).to_pylist(), key
    if mode == "video":
        for side in ("from", "to"):
            col = f"videos/observation.images.head/{side}_timestamp"
            assert [e[col] for e in episodes] == lerobot_eps.column(col).to_pylist()
        assert (root / "videos/observation.images.head/chunk-000/file-000.mp4").is_file()
    else:
        assert not (root / "videos").exists()
    assert sorted(json.loads((root / "meta/stats.json").read_text())) == sorted(
        json.loads((LEROBOT / mode / "meta/stats.json").read_text())
    )


def test_global_stats_are_exact_over_all_frames(tmp_path: Path) -> None:
    root = write_fixture_like(tmp_path / "ds", visual="image", lengths=(3, 7, 5))
    stats = json.loads((root / "meta/stats.json").read_text())
    reader = DatasetReader(root)
    frames = [reader.episode(i).frames for i in range(3)]
    for key in ("observation.state", "action", "next.done", "index", "frame_index"):
        full = np.concatenate([f[key] for f in frames]).astype(np.float64)
        np.testing.assert_allclose(stats[key]["mean"], full.mean(axis=0))
        np.testing.assert_allclose(stats[key]["std"], full.std(axis=0), atol=1e-12)
        np.testing.assert_allclose(stats[key]["min"], full.min(axis=0))
        for name, q in QUANTILES.items():
            np.testing.assert_allclose(stats[key][name], np.quantile(full, q, axis=0))
        assert stats[key]["count"] == [15]
    px = np.concatenate([f["observation.images.head"] for f in frames]).reshape(-1, 3) / 255.0
    img = stats["observation.images.head"]
    np.testing.assert_allclose(np.array(img["mean"]).reshape(3), px.mean(axis=0))
    np.testing.assert_allclose(np.array(img["q50"]).reshape(3), np.quantile(px, 0.5, axis=0))
    assert np.array(img["std"]).shape == (3, 1, 1)
    assert stats["next.done"]["max"] == [True] and stats["action"]["max"] == [4]
    # per-episode stats are stored too
    ep1 = reader.episode_stats(1)
    np.testing.assert_allclose(
        ep1["observation.state"]["mean"], frames[1]["observation.state"].mean(axis=0), rtol=1e-6
    )


def test_files_roll_over_by_size_and_chunk(tmp_path: Path) -> None:
    root = write_fixture_like(
        tmp_path / "ds",
        lengths=(3, 4, 5),
        data_files_size_in_mb=0,
        video_files_size_in_mb=0,
        chunks_size=2,
    )
    data = sorted(p.relative_to(root).as_posix() for p in (root / "data").rglob("*.parquet"))
    assert data == [
        "data/chunk-000/file-000.parquet",
        "data/chunk-000/file-001.parquet",
        "data/chunk-001/file-000.parquet",
    ]
    videos = sorted(p.name for p in (root / "videos").rglob("*.mp4"))
    assert len(videos) == 3
    reader = DatasetReader(root)
    assert [e.videos["observation.images.head"]["from_timestamp"] for e in reader.episodes] == [
        0,
        0,
        0,
    ]
    assert [(e.data_chunk_index, e.data_file_index) for e in reader.episodes] == [
        (0, 0),
        (0, 1),
        (1, 0),
    ]
    ep = reader.episode(2)
    assert ep.frames["observation.images.head"].shape == (5, 48, 64, 3)
    np.testing.assert_array_equal(ep.frames["frame_index"][:, 0], np.arange(5))
    assert ep.frames["index"][0, 0] == 7


def test_video_frames_are_encoded_as_they_arrive(tmp_path: Path) -> None:
    with DatasetWriter(tmp_path / "ds", fps=2, features=fixture_features("video")) as w:
        for k in range(4):
            w.add_frame(fixture_frame(0, k, 4), "t")
        assert w._buf["observation.images.head"] == []
        assert w._cameras.encoder("observation.images.head").frames == 4
        w.save_episode()


def test_sidecar_metadata_and_write_dataset(tmp_path: Path) -> None:
    eps = [({"observation.state": np.ones((3, 2)), "action": np.zeros((3, 1), np.int64)}, "a")]
    root = write_dataset(tmp_path / "ds", eps, fps=10, features=SMALL, metadata={"actions": ["F"]})
    side = json.loads((root / "meta/dockrl.json").read_text())
    data = root / "data/chunk-000/file-000.parquet"
    digest = hashlib.sha256(data.read_bytes()).hexdigest()
    files = {"data/chunk-000/file-000.parquet": {"size": data.stat().st_size, "sha256": digest}}
    assert side == {"actions": ["F"], "files": files}
    assert DatasetReader(root).metadata == side
    bad = [({"observation.state": np.ones((3, 2)), "action": np.zeros((2, 1))}, "a")]
    with pytest.raises(FeatureError, match=r"episode 0: columns differ in length"):
        write_dataset(tmp_path / "bad", bad, fps=10, features=SMALL)
    assert not (tmp_path / "bad").exists()


def test_default_columns_and_given_timestamps(tmp_path: Path) -> None:
    with DatasetWriter(tmp_path / "ds", fps=4, features=SMALL) as w:
        for k in range(3):
            w.add_frame({**_frame(k), "timestamp": 0.25 * k, "index": 99}, "a")
        w.save_episode()
        for k in range(2):
            w.add_frame(_frame(k), "b")
        w.save_episode()
    table = DatasetReader(tmp_path / "ds").table()
    assert table.column("index").to_pylist() == [0, 1, 2, 3, 4]
    assert table.column("task_index").to_pylist() == [0, 0, 0, 1, 1]
    assert table.column("timestamp").to_pylist() == [0.0, 0.25, 0.5, 0.0, 0.25]
    assert table.schema.field("timestamp").type == "float"


def test_exception_or_ctrl_c_leaves_nothing(tmp_path: Path) -> None:
    for exc in (RuntimeError("boom"), KeyboardInterrupt()):
        with (
            pytest.raises(type(exc)),
            DatasetWriter(tmp_path / "ds", fps=2, features=fixture_features()) as w,
        ):
            w.add_frame(fixture_frame(0, 0, 2), "t")
            w.save_episode()
            w.add_frame(fixture_frame(0, 1, 2), "t")
            raise exc
        assert list(tmp_path.iterdir()) == []


def test_killed_writer_leaves_no_dataset(tmp_path: Path) -> None:
    script = textwrap.dedent(
        f"""
        import sys, time
        sys.path.insert(0, {str(Path(__file__).resolve().parents[3])!r})
        from tests.datasets.format_support import fixture_features, fixture_frame
        from dockrl.datasets.lerobot.writer import DatasetWriter
        w = DatasetWriter({str(tmp_path / "ds")!r}, fps=2, features=fixture_features())
        w.add_frame(fixture_frame(0, 0, 2), "t"); w.save_episode()
        print("written", flush=True)
        time.sleep(60)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "written"
        assert any(p.name.startswith(".ds.tmp-") for p in tmp_path.iterdir())
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert not (tmp_path / "ds").exists()


def test_overwrite_rules(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    write_dataset(
        root,
        [({"observation.state": np.ones((2, 2)), "action": [[1], [2]]}, "a")],
        fps=5,
        features=SMALL,
    )
    with pytest.raises(OutputExistsError, match=r"ds: already exists \(pass overwrite=True"):
        DatasetWriter(root, fps=5, features=SMALL)
    write_dataset(
        root,
        [({"observation.state": np.zeros((4, 2)), "action": np.zeros((4, 1))}, "b")],
        fps=5,
        features=SMALL,
        overwrite=True,
    )
    reader = DatasetReader(root)
    assert reader.num_frames == 4 and reader.tasks == ["b"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]
    # a failed overwrite keeps the old dataset
    with pytest.raises(RuntimeError), DatasetWriter(root, fps=5, features=SMALL, overwrite=True):
        raise RuntimeError
    assert DatasetReader(root).num_frames == 4


def test_frame_errors_name_the_field(tmp_path: Path) -> None:
    w = DatasetWriter(
        tmp_path / "ds", fps=5, features={**SMALL, "cam": Feature("image", (4, 4, 3))}
    )
    img = np.zeros((4, 4, 3), np.uint8)
    with pytest.raises(FeatureError, match=r"frame 0: missing feature\(s\) \['cam'\]"):
        w.add_frame(_frame(0), "t")
    with pytest.raises(FeatureError, match=r"frame 0: unknown feature\(s\) \['extra'\]"):
        w.add_frame({**_frame(0), "cam": img, "extra": 1}, "t")
    with pytest.raises(
        FeatureError,
        match=r"frame 0 of episode 0: observation\.state: expected shape \[2\], got \[3\]",
    ):
        w.add_frame({**_frame(0), "observation.state": [1, 2, 3], "cam": img}, "t")
    with pytest.raises(
        FeatureError, match=r"action: expected int64 values, got non-integer \[0\.5\]"
    ):
        w.add_frame({**_frame(0), "action": [0.5], "cam": img}, "t")
    with pytest.raises(FeatureError, match=r"action: expected int64 values, got dtype <U1"):
        w.add_frame({**_frame(0), "action": ["a"], "cam": img}, "t")
    with pytest.raises(
        FeatureError, match=r"cam: expected an image of shape \[4, 4, 3\], got \[4, 4\]"
    ):
        w.add_frame({**_frame(0), "cam": img[..., 0]}, "t")
    with pytest.raises(FeatureError, match=r"cam: float images must be in \[0, 1\]"):
        w.add_frame({**_frame(0), "cam": np.full((4, 4, 3), 2.0)}, "t")
    with pytest.raises(
        FeatureError, match=r"cam: expected uint8 \(or float in \[0, 1\]\) pixels, got int16"
    ):
        w.add_frame({**_frame(0), "cam": img.astype(np.int16)}, "t")
    with pytest.raises(FeatureError, match=r"task: expected a non-empty string"):
        w.add_frame({**_frame(0), "cam": img}, "")
    with pytest.raises(FeatureError, match=r"episode 0: no frames were added"):
        w.save_episode()
    with pytest.raises(DatasetError, match=r"no episodes were saved"):
        w.finalize()
    w.add_frame({**_frame(0), "cam": np.transpose(img, (2, 0, 1))}, "t")  # CHW accepted
    with pytest.raises(
        DatasetError, match=r"episode 0: 1 frames were added but save_episode\(\) was not called"
    ):
        w.finalize()
    with pytest.raises(DatasetError, match=r"dockrl\.json: k: not JSON-serializable"):
        w.set_metadata("k", object())
    w.abort()
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(DatasetError, match=r"writer is closed"):
        w.add_frame({**_frame(0), "cam": img}, "t")


def test_constructor_errors(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match=r"ds: fps: must be a positive integer, got 2\.5"):
        DatasetWriter(tmp_path / "ds", fps=2.5, features=SMALL)  # type: ignore[arg-type]
    with pytest.raises(
        FeatureError, match=r"features: need at least one feature besides the defaults"
    ):
        DatasetWriter(tmp_path / "ds", fps=2, features={"index": Feature("int64", (1,))})
    with pytest.raises(FeatureError, match=r"features\.x: expected a Feature, got dict"):
        DatasetWriter(tmp_path / "ds", fps=2, features={"x": {"dtype": "int64"}})  # type: ignore[dict-item]
    with pytest.raises(DatasetError, match=r"chunks_size: must be positive"):
        DatasetWriter(tmp_path / "ds", fps=2, features=SMALL, chunks_size=0)
    assert list(tmp_path.iterdir()) == []


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    lengths=st.lists(st.integers(1, 6), min_size=1, max_size=4),
    dtype=st.sampled_from(["float32", "float64", "int64", "int32", "bool"]),
    width=st.integers(1, 4),
    seed=st.integers(0, 2**16),
)
def test_round_trip_any_numeric_feature(
    tmp_path_factory: pytest.TempPathFactory, lengths: list[int], dtype: str, width: int, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    feats = {"x": Feature(dtype, (width,)), "cam": Feature("image", (2, 3, 3))}
    episodes = []
    for n in lengths:
        x = (rng.normal(size=(n, width)) * 10).astype(dtype)
        cam = rng.integers(0, 256, size=(n, 2, 3, 3), dtype=np.uint8)
        episodes.append(({"x": x, "cam": cam}, f"task {n % 2}"))
    root = write_dataset(tmp_path_factory.mktemp("rt") / "ds", episodes, fps=3, features=feats)
    reader = DatasetReader(root)
    assert reader.num_frames == sum(lengths)
    stats = json.loads((root / "meta/stats.json").read_text())
    full = np.concatenate([cols["x"] for cols, _ in episodes]).astype(np.float64)
    np.testing.assert_allclose(stats["x"]["q10"], np.quantile(full, 0.1, axis=0))
    for (cols, task), ep in zip(episodes, reader.iter_episodes(), strict=True):
        assert ep.task == task
        assert ep.frames["x"].dtype == np.dtype(dtype)
        np.testing.assert_array_equal(ep.frames["x"], cols["x"])
        np.testing.assert_array_equal(ep.frames["cam"], cols["cam"])
        np.testing.assert_allclose(ep.frames["timestamp"][:, 0], np.arange(len(cols["x"])) / 3)


def _video_dataset(root: Path, fail_at: int | None = None) -> None:
    feats = {**SMALL, "cam": Feature("video", (16, 24, 3))}
    rng = np.random.default_rng(7)
    with DatasetWriter(root, fps=10, features=feats) as w:
        for ep, n in enumerate((5, 3)):
            for k in range(n):
                if fail_at == ep * 10 + k:
                    raise RuntimeError("stop here")
                img = rng.integers(0, 256, (16, 24, 3), dtype=np.uint8)
                w.add_frame({**_frame(k), "cam": img}, "t")
            w.save_episode()


def _encoder_threads() -> list[str]:
    import threading

    return [t.name for t in threading.enumerate() if t.name.startswith("dockrl-video")]


def test_threaded_video_encoding_is_reproducible_and_aborts_cleanly(tmp_path: Path) -> None:
    # frames are encoded by a thread; the files must not depend on its timing
    _video_dataset(tmp_path / "a")
    _video_dataset(tmp_path / "b")
    for rel in (
        "videos/cam/chunk-000/file-000.mp4",
        "meta/stats.json",
        "data/chunk-000/file-000.parquet",
    ):
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes(), rel
    assert _encoder_threads() == []
    with pytest.raises(RuntimeError, match="stop here"):
        _video_dataset(tmp_path / "c", fail_at=11)  # in the second episode
    assert not (tmp_path / "c").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b"]
    assert _encoder_threads() == []


# --- whole episodes: add_episode -----------------------------------------------------
def _numeric_features() -> dict[str, Feature]:
    return {
        "observation.state": Feature("float32", (2,), ["x", "y"]),
        "action": Feature("int64", (1,)),
    }


def test_add_episode_equals_the_frame_loop(tmp_path: Path) -> None:
    feats = {**_numeric_features(), "cam": Feature("video", (16, 16, 3))}
    state = np.arange(10, dtype=np.float32).reshape(5, 2)
    action = np.arange(5) % 2
    frames = [np.full((16, 16, 3), 40 * k, np.uint8) for k in range(5)]
    with DatasetWriter(tmp_path / "loop", fps=5, features=feats) as w:
        for k in range(5):
            w.add_frame({"observation.state": state[k], "action": action[k], "cam": frames[k]}, "t")
        w.save_episode()
    with DatasetWriter(tmp_path / "whole", fps=5, features=feats) as w:
        w.add_episode(
            {"observation.state": state, "action": action}, ["t"] * 5, visual={"cam": iter(frames)}
        )
    assert tree_hashes(tmp_path / "loop") == tree_hashes(tmp_path / "whole")


def test_add_episode_adopts_a_source_segment(tmp_path: Path) -> None:
    from dockrl.datasets.lerobot.stats import ImageHistogram

    feats = {**_numeric_features(), "cam": Feature("video", (16, 16, 3))}
    cols = {"observation.state": np.zeros((4, 2)), "action": np.zeros(4, np.int64)}
    frames = [np.full((16, 16, 3), 30 * k, np.uint8) for k in range(4)]
    src = tmp_path / "src"
    with DatasetWriter(src, fps=5, features=feats) as w:
        w.add_episode(cols, ["a"] * 4, visual={"cam": iter(frames)})
    seg = DatasetReader(src).source_video(0, "cam")
    hist = ImageHistogram()
    hist.add(frames[0])
    with DatasetWriter(tmp_path / "out", fps=5, features=feats) as w:
        w.add_episode(cols, ["a"] * 4, visual={"cam": seg}, histograms={"cam": hist})
        w.add_episode(cols, ["b"] * 4, visual={"cam": iter(frames[::-1])})
        w.add_episode(cols, ["a"] * 4, visual={"cam": seg}, histograms={"cam": hist})
    reader = DatasetReader(tmp_path / "out")
    assert [e.videos["cam"]["file_index"] for e in reader.episodes] == [0, 1, 0]
    assert (tmp_path / "out" / reader.info.video_file("cam", 0, 0)).read_bytes() == (
        seg.path.read_bytes()
    )
    np.testing.assert_array_equal(reader.episode(2).frames["cam"], reader.episode(0).frames["cam"])
    assert reader.tasks == ["a", "b"]
    stored = reader.episode_histograms(0)
    assert stored is not None and stored["cam"].frames == 1


def test_add_episode_errors(tmp_path: Path) -> None:
    from dockrl.datasets.lerobot._video_files import SourceVideo

    feats = {**_numeric_features(), "cam": Feature("video", (16, 16, 3))}
    cols = {"observation.state": np.zeros((3, 2)), "action": np.zeros(3, np.int64)}
    img = np.zeros((16, 16, 3), np.uint8)
    w = DatasetWriter(tmp_path / "ds", fps=5, features=feats)
    with pytest.raises(FeatureError, match=r"episode 0: missing feature\(s\) \['cam'\]"):
        w.add_episode(cols, ["t"] * 3)
    with pytest.raises(FeatureError, match=r"episode 0: action: expected shape \[3, 1\]"):
        w.add_episode({**cols, "action": np.zeros(2)}, ["t"] * 3, visual={"cam": iter([img])})
    with pytest.raises(FeatureError, match=r"action: expected int64 values, got non-integer"):
        w.add_episode({**cols, "action": np.full(3, 0.5)}, ["t"] * 3, visual={"cam": iter([])})
    with pytest.raises(FeatureError, match=r"episode 0: cam: 2 frames for 3 rows"):
        w.add_episode(cols, ["t"] * 3, visual={"cam": iter([img, img])})
    seg = SourceVideo(tmp_path / "x.mp4", 0.0, 0.6)
    with pytest.raises(DatasetError, match=r"cam: reused pixels need histograms\['cam'\]"):
        w.add_episode(cols, ["t"] * 3, visual={"cam": seg})
    w.abort()
    image_feats = {**_numeric_features(), "cam": Feature("image", (16, 16, 3))}
    w = DatasetWriter(tmp_path / "im", fps=5, features=image_feats)
    with pytest.raises(FeatureError, match=r"cam: a image feature cannot take SourceVideo"):
        w.add_episode(cols, ["t"] * 3, visual={"cam": seg})
    bad = np.empty(3, dtype=object)
    bad[:] = [b"x", b"y", 3]
    with pytest.raises(FeatureError, match=r"cam: expected 3 encoded images \(bytes\)"):
        w.add_episode(cols, ["t"] * 3, visual={"cam": bad}, stats={"cam": {}})
    w.abort()
    assert not (tmp_path / "ds").exists() and not (tmp_path / "im").exists()


def test_reused_pixels_without_histograms_need_dataset_stats(tmp_path: Path) -> None:
    feats = {**_numeric_features(), "cam": Feature("image", (16, 16, 3))}
    cols = {"observation.state": np.zeros((2, 2)), "action": np.zeros(2, np.int64)}
    png = np.empty(2, dtype=object)
    from dockrl.datasets.lerobot.tables import encode_png

    png[:] = [encode_png(np.zeros((16, 16, 3), np.uint8))] * 2
    ep_stats = {"min": np.zeros((3, 1, 1)), "max": np.zeros((3, 1, 1)), "count": np.array([2])}
    w = DatasetWriter(tmp_path / "ds", fps=5, features=feats)
    w.add_episode(cols, ["t"] * 2, visual={"cam": png}, stats={"cam": ep_stats})
    with pytest.raises(DatasetError, match=r"cam: episodes without pixel histograms need"):
        w.finalize()
    w.abort()
    with DatasetWriter(tmp_path / "ok", fps=5, features=feats) as w:
        w.add_episode(cols, ["t"] * 2, visual={"cam": png}, stats={"cam": ep_stats})
        w.set_dataset_stats("cam", {"max": np.full((3, 1, 1), 0.5)})
    reader = DatasetReader(tmp_path / "ok")
    assert reader.stats["cam"]["max"].tolist() == [[[0.5]], [[0.5]], [[0.5]]]
    assert reader.episode_histograms(0) is None  # not stored: some episode had none
    np.testing.assert_array_equal(reader.episode(0).frames["cam"], np.zeros((2, 16, 16, 3)))

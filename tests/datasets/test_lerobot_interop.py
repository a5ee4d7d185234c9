"""Interop with the real lerobot 0.4.4 (runs tests/interop_scripts/lerobot_probe.py).

(a) datasets written by dockrl (video and image mode) load with
``LeRobotDataset`` with equal state/action/timestamps/task text and frames
close to the source; (b) datasets lerobot itself creates read correctly in
dockrl. One probe process does all the lerobot work (torch imports once).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.video import VideoConfig
from dockrl.datasets.lerobot.writer import DatasetWriter
from tests.lerobot_batch import run_probe_batch

pytestmark = pytest.mark.interop

H, W, FPS = 48, 64, 5
LENGTHS = (6, 7, 9)
TASKS = ("dock forward", "dock forward from the left")
VIDEO_MAE = 6.0  # mean abs error (0..255) allowed after AV1 crf 30


def source_image(e: int, k: int) -> np.ndarray:
    """A smooth gradient plus a moving square: compressible but frame-distinct."""
    img = np.zeros((H, W, 3), dtype=np.uint8)
    img[..., 0] = (15 * k + 40 * e) % 200
    img[..., 2] = np.linspace(0, 200, W, dtype=np.uint8)[None, :]
    img[8:24, 8 + 2 * k : 24 + 2 * k, 1] = 230
    return img


def source_frames() -> list[tuple[dict[str, np.ndarray], str]]:
    out = []
    for e, n in enumerate(LENGTHS):
        frames: dict[str, Any] = {
            "observation.state": np.stack(
                [np.array([40 - 2.5 * k, 0.1 * e, -0.05 * k], np.float32) for k in range(n)]
            ),
            "action": np.array([[k % 6] for k in range(n)], np.int64),
            "next.reward": np.array([[float(k == n - 1)] for k in range(n)], np.float32),
            "next.done": np.array([[k == n - 1] for k in range(n)], bool),
            "observation.images.head": np.stack([source_image(e, k) for k in range(n)]),
        }
        out.append((frames, TASKS[e % 2]))
    return out


def write_dockrl(root: Path, mode: str, **kwargs: Any) -> Path:
    features = {
        "observation.state": Feature("float32", (3,), ["d", "phi", "alpha"]),
        "action": Feature("int64", (1,), ["action_index"]),
        "next.reward": Feature("float32", (1,)),
        "next.done": Feature("bool", (1,)),
        "observation.images.head": Feature("video", (H, W, 3), ["height", "width", "channels"]),
    }
    with DatasetWriter(
        root,
        fps=FPS,
        features=features,
        robot_type="dockrl_test",
        use_videos=mode == "video",
        video=VideoConfig(preset=12),
        **kwargs,
    ) as writer:
        for frames, task in source_frames():
            for t in range(len(frames["action"])):
                writer.add_frame({k: v[t] for k, v in frames.items()}, task)
            writer.save_episode()
    return root


@pytest.fixture(scope="module")
def probe_run(lerobot_py: str, tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("interop")
    jobs = []
    for mode in ("video", "image"):
        write_dockrl(base / f"dockrl-{mode}", mode)
        jobs.append(["load", str(base / f"dockrl-{mode}"), str(base / f"loaded-{mode}")])
        jobs.append(["create", str(base / f"lerobot-{mode}"), mode, str(base / f"made-{mode}")])
    # every episode in its own data and video file, two files per chunk directory
    rolled = {"data_files_size_in_mb": 0, "video_files_size_in_mb": 0, "chunks_size": 2}
    write_dockrl(base / "dockrl-rolled", "video", **rolled)
    jobs.append(["load", str(base / "dockrl-rolled"), str(base / "loaded-rolled")])
    # dockrl merge: the rolled dataset's files adopted after the video one's, no re-encode
    from dockrl.datasets.lerobot.merge import merge_datasets

    merge_datasets([base / "dockrl-video", base / "dockrl-rolled"], base / "dockrl-merged")
    jobs.append(["load", str(base / "dockrl-merged"), str(base / "loaded-merged")])
    jobs.append(_two_camera_job(base))
    jobs += _passthrough_jobs(base)
    jobs += _corpus_jobs(base)
    jobs += _compressed_jobs(base)
    run_probe_batch(lerobot_py, jobs, base)
    return base


def _two_camera_job(base: Path) -> list[str]:
    """An ingested recording with two cameras (head 48x64 raw at 10 Hz, wrist 32x40 JPEG
    at 5 Hz; tests/pipeline/stages/test_ingest_cameras.py)."""
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest
    from tests.pipeline.stages.test_ingest_cameras import _map, _recording

    rec = _recording(base / "two-camera.mcap", 8)
    ingest([rec], _map(base), base / "dockrl-cameras", IngestOptions(workers=0))
    return ["load", str(base / "dockrl-cameras"), str(base / "loaded-cameras")]


PASSTHROUGH = ("h264", "h265")


def _passthrough_jobs(base: Path) -> list[list[str]]:
    """Recordings of compressed video (foxglove.CompressedVideo), ingested by passthrough:
    two files, so two adopted MP4s per dataset (tests/pipeline/stages/test_ingest_video.py)."""
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest
    from tests.mcap_builders import as_video, docking_messages, topic_map_toml, write_protobuf

    jobs = []
    tmap = base / "video-map.toml"
    tmap.write_text(topic_map_toml("protobuf"))
    for kind in PASSTHROUGH:
        recs = [
            write_protobuf(
                base / f"{kind}-{i}.mcap",
                as_video(docking_messages(7 + i, camera=(H, W), start=10**18 + i), kind, gop=3),
            )
            for i in range(2)
        ]
        result = ingest(recs, tmap, base / f"dockrl-{kind}", IngestOptions(workers=0))
        assert all(
            f["video"]["/camera/head/image_raw"]["decoded_frames"] == 0
            for f in result.report["files"]
        )
        jobs.append(["load", str(base / f"dockrl-{kind}"), str(base / f"loaded-{kind}")])
    return jobs


@pytest.mark.parametrize("kind", PASSTHROUGH)
def test_lerobot_decodes_passthrough_video(probe_run: Path, kind: str) -> None:
    """LeRobot decodes the recorded packets dockrl remuxed, as dockrl's reader does."""
    got = np.load(probe_run / f"loaded-{kind}" / "frames.npz")
    meta = json.loads((probe_run / f"loaded-{kind}" / "meta.json").read_text())
    ours = DatasetReader(probe_run / f"dockrl-{kind}")
    assert meta["num_frames"] == 15 == ours.num_frames
    key = "observation.images.head"
    want = np.stack([f for e in range(2) for f in ours.iter_video_frames(e, key)])
    assert got[key].shape == want.shape
    assert np.abs(got[key].astype(float) - want).mean() < 1.0


def test_lerobot_loads_both_cameras_of_an_ingested_recording(probe_run: Path) -> None:
    from tests.pipeline.stages.test_ingest_cameras import KEYS

    got = np.load(probe_run / "loaded-cameras" / "frames.npz")
    meta = json.loads((probe_run / "loaded-cameras" / "meta.json").read_text())
    ours = DatasetReader(probe_run / "dockrl-cameras")
    assert meta["num_frames"] == 8 == ours.num_frames
    assert sorted(meta["video_keys"]) == sorted(meta["camera_keys"]) == sorted(KEYS)
    assert set(meta["stats_keys"]) >= set(KEYS)
    for key in KEYS:
        want = np.stack(list(ours.iter_video_frames(0, key)))
        assert got[key].shape == want.shape, key
        assert np.abs(got[key].astype(float) - want).mean() < 1.0, key


def _corpus_jobs(base: Path) -> list[list[str]]:
    """Ingest every corpus input that ingests (tests/corpus_cases.py); lerobot loads each."""
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest
    from tests.conftest import real_recordings_dir
    from tests.corpus_cases import ok_cases

    corpus = real_recordings_dir()
    if corpus is None:
        return []
    jobs = []
    for i, (rel, case) in enumerate(sorted(ok_cases().items())):
        ds = base / f"corpus-{i:02d}"
        ingest([corpus / rel], case.map_path, ds, IngestOptions(workers=0))
        jobs.append(["load", str(ds), str(base / f"loaded-corpus-{i:02d}")])
    return jobs


#: a corpus bag compressed as rosbag2 does, per mode (tests/ros_builders.py)
COMPRESSED = ("ros2-db3-inorbit-sensors", ("file", "message"))


def _compressed_jobs(base: Path) -> list[list[str]]:
    """Copies of a corpus bag compressed per file and per message, ingested; lerobot loads."""
    import shutil

    from dockrl.pipeline.stages.ingest import IngestOptions, ingest
    from tests.conftest import real_recordings_dir
    from tests.corpus_cases import CASES
    from tests.ros_builders import compress_bag_files, compress_db3_messages

    corpus = real_recordings_dir()
    if corpus is None:
        return []
    folder, modes = COMPRESSED
    jobs = []
    for mode in modes:
        bag = base / f"zstd-{mode}" / folder
        shutil.copytree(corpus / folder, bag)
        (compress_bag_files if mode == "file" else compress_db3_messages)(bag)
        ingest(
            [bag], CASES[folder].map_path, base / f"dockrl-zstd-{mode}", IngestOptions(workers=0)
        )
        jobs.append(["load", str(base / f"dockrl-zstd-{mode}"), str(base / f"loaded-zstd-{mode}")])
    return jobs


def test_lerobot_loads_compressed_bags_as_the_plain_one(probe_run: Path, corpus: Path) -> None:
    from dockrl.pipeline.stages.ingest import IngestOptions, ingest
    from tests.corpus_cases import CASES

    folder, modes = COMPRESSED
    plain = ingest(
        [corpus / folder],
        CASES[folder].map_path,
        probe_run / "plain-zstd",
        IngestOptions(workers=0),
    )
    want = DatasetReader(plain.output).table(["observation.state", "action"])
    for mode in modes:
        got = np.load(probe_run / f"loaded-zstd-{mode}" / "frames.npz")
        meta = json.loads((probe_run / f"loaded-zstd-{mode}" / "meta.json").read_text())
        assert meta["num_frames"] == CASES[folder].frames, mode
        for key in ("observation.state", "action"):
            ref = np.array(want.column(key).to_pylist()).astype(got[key].dtype)
            np.testing.assert_array_equal(got[key].reshape(ref.shape), ref, err_msg=mode)


def test_lerobot_loads_every_ingested_corpus_recording(probe_run: Path, corpus: Path) -> None:
    from tests.corpus_cases import ok_cases

    for i, (rel, case) in enumerate(sorted(ok_cases().items())):
        ours = DatasetReader(probe_run / f"corpus-{i:02d}")
        meta = json.loads((probe_run / f"loaded-corpus-{i:02d}" / "meta.json").read_text())
        got = np.load(probe_run / f"loaded-corpus-{i:02d}" / "frames.npz")
        assert meta["num_frames"] == case.frames == ours.num_frames, rel
        assert meta["num_episodes"] == case.episodes, rel
        table = ours.table(["observation.state", "action"])
        for key in ("observation.state", "action"):
            want = np.array(table.column(key).to_pylist())
            # lerobot hands float64 features out as float32 tensors: compare in its dtype
            with np.errstate(over="ignore"):
                want = want.astype(got[key].dtype)
            np.testing.assert_array_equal(got[key].reshape(want.shape), want, err_msg=rel)
        for cam in meta["camera_keys"]:
            assert got[cam].shape[0] == case.frames, rel


@pytest.mark.parametrize("mode", ["video", "image", "rolled"])
def test_lerobot_loads_dockrl_dataset(probe_run: Path, mode: str) -> None:
    got = np.load(probe_run / f"loaded-{mode}" / "frames.npz")
    meta = json.loads((probe_run / f"loaded-{mode}" / "meta.json").read_text())
    if mode == "rolled":
        assert (probe_run / "dockrl-rolled/data/chunk-001/file-000.parquet").is_file()
        mode = "video"
    assert set(meta["stats_keys"]) >= {"observation.state", "action", "observation.images.head"}
    src = source_frames()
    n_total = sum(LENGTHS)
    assert meta["num_frames"] == n_total
    assert meta["num_episodes"] == len(LENGTHS)
    assert meta["task_table"] == list(TASKS)
    assert meta["tasks"] == [task for (f, task) in src for _ in range(len(f["action"]))]
    assert (meta["video_keys"] == ["observation.images.head"]) == (mode == "video")
    state = np.concatenate([f["observation.state"] for f, _ in src])
    np.testing.assert_array_equal(got["observation.state"], state)
    action = np.concatenate([f["action"] for f, _ in src]).reshape(-1)
    np.testing.assert_array_equal(got["action"].reshape(-1), action)
    assert got["action"].dtype == np.int64
    done = np.concatenate([f["next.done"] for f, _ in src]).reshape(-1)
    np.testing.assert_array_equal(got["next.done"].reshape(-1), done)
    assert got["next.done"].dtype == np.bool_
    reward = np.concatenate([f["next.reward"] for f, _ in src]).reshape(-1)
    np.testing.assert_array_equal(got["next.reward"].reshape(-1), reward)
    ts = np.concatenate([np.arange(n) / FPS for n in LENGTHS])
    np.testing.assert_allclose(got["timestamp"].reshape(-1), ts, atol=1e-6)
    np.testing.assert_array_equal(
        got["episode_index"].reshape(-1), np.repeat(np.arange(len(LENGTHS)), LENGTHS)
    )
    images = np.concatenate([f["observation.images.head"] for f, _ in src])
    mae = np.abs(got["observation.images.head"].astype(float) - images).mean(axis=(1, 2, 3))
    if mode == "image":
        assert mae.max() == 0.0
    else:
        assert mae.max() < VIDEO_MAE, mae
        # every decoded frame is nearest to its own source frame (no off-by-one)
        dist = np.abs(
            got["observation.images.head"][:, None].astype(float) - images[None].astype(float)
        ).mean(axis=(2, 3, 4))
        np.testing.assert_array_equal(dist.argmin(axis=1), np.arange(n_total))


def test_lerobot_loads_a_merged_dataset(probe_run: Path) -> None:
    got = np.load(probe_run / "loaded-merged" / "frames.npz")
    meta = json.loads((probe_run / "loaded-merged" / "meta.json").read_text())
    reader = DatasetReader(probe_run / "dockrl-merged")
    assert meta["num_episodes"] == 2 * len(LENGTHS) == reader.num_episodes
    assert meta["task_table"] == list(TASKS)
    ours = {k: [] for k in ("observation.state", "observation.images.head", "index")}
    for ep in reader.iter_episodes():
        for key, values in ours.items():
            values.append(ep.frames[key])
    for key, values in ours.items():
        want = np.concatenate(values)
        np.testing.assert_array_equal(got[key].reshape(want.shape), want, err_msg=key)


@pytest.mark.parametrize("mode", ["video", "image"])
def test_dockrl_reads_lerobot_created_dataset(probe_run: Path, mode: str) -> None:
    expected = np.load(probe_run / f"made-{mode}" / "expected.npz")
    exp_meta = json.loads((probe_run / f"made-{mode}" / "expected.json").read_text())
    reader = DatasetReader(probe_run / f"lerobot-{mode}")
    assert [e.length for e in reader.episodes] == exp_meta["lengths"]
    assert reader.info.robot_type == "probe_bot"
    assert reader.info.features["observation.images.head"].dtype == mode
    episodes = list(reader.iter_episodes())
    frames = {k: np.concatenate([ep.frames[k] for ep in episodes]) for k in episodes[0].frames}
    np.testing.assert_array_equal(frames["observation.state"], expected["observation.state"])
    np.testing.assert_array_equal(frames["action"], expected["action"])
    assert frames["action"].dtype == np.int64
    np.testing.assert_array_equal(frames["next.done"], expected["next.done"])
    assert frames["next.done"].dtype == np.bool_
    np.testing.assert_array_equal(frames["next.reward"], expected["next.reward"])
    tasks = [ep.task for ep in episodes for _ in range(ep.length)]
    assert tasks == exp_meta["tasks"]
    err = np.abs(
        frames["observation.images.head"].astype(float) - expected["observation.images.head"]
    )
    if mode == "image":
        assert err.max() == 0.0
    else:
        assert err.mean(axis=(1, 2, 3)).max() < VIDEO_MAE
    # lerobot's own stats load in dockrl with the full stat set
    assert set(reader.stats["observation.state"]) >= {"min", "max", "mean", "std", "q01", "q99"}

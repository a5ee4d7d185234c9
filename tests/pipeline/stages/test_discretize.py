"""Tests of dockrl.pipeline.stages.discretize: the discretize stage on real and tiny datasets."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.spec.discretizer import Discretizer, SpecBundle, load_preset
from dockrl.errors import DatasetError, NotDiscretizedError, OutputExistsError, SpecError
from dockrl.pipeline.stages.discretize import (
    ACTION_INDEX,
    STATE_BINS,
    STATE_INDEX,
    coverage_dir_for,
    discretize_dataset,
    drop_frames,
    load_demonstration_arrays,
    output_metadata,
)
from tests.lerobot_batch import run_probe_batch
from tests.pipeline.stages.discretize_support import (
    DOCK,
    copy_fixture,
    forward_dataset,
    ramp,
    tree_hashes,
)


def _frames(root: Path, key: str) -> np.ndarray:
    reader = DatasetReader(root)
    return np.concatenate([ep.frames[key] for ep in reader.iter_episodes()])


def _spec(**var_overrides: object) -> SpecBundle:
    raw = load_preset("dock-forward").to_dict()
    raw["variables"][0].update(var_overrides)
    return SpecBundle.from_dict(raw, "test-spec.toml")


def test_discretize_lerobot_fixture_image(tmp_path: Path) -> None:
    src = copy_fixture("image", tmp_path)
    before = tree_hashes(src)
    out = tmp_path / "disc"
    result = discretize_dataset(src, out, "dock-forward")
    assert tree_hashes(src) == before
    assert (result.n_episodes, result.n_frames, result.dropped_frames) == (3, 30, 0)
    reader = DatasetReader(out)
    feats = reader.info.features
    assert feats[STATE_BINS].shape == (3,) and feats[STATE_BINS].names == ["d", "phi", "alpha"]
    assert feats[STATE_INDEX].shape == (1,) and feats[ACTION_INDEX].names == DOCK
    disc = load_preset("dock-forward").discretizer
    state = _frames(src, "observation.state")
    bins, index = disc.transform(state)
    np.testing.assert_array_equal(_frames(out, STATE_BINS), bins)
    np.testing.assert_array_equal(_frames(out, STATE_INDEX).reshape(-1), index)
    np.testing.assert_array_equal(
        _frames(out, ACTION_INDEX), _frames(src, "action")
    )  # names ["action_index"]: values are our indices
    np.testing.assert_array_equal(_frames(out, "observation.state"), state)
    np.testing.assert_array_equal(
        _frames(out, "observation.images.head"), _frames(src, "observation.images.head")
    )
    assert [e.tasks for e in reader.episodes] == [e.tasks for e in DatasetReader(src).episodes]
    side = reader.sidecar
    assert side.spec is not None and side.spec.discretizer == disc
    assert Discretizer.from_dict(reader.metadata["spec"]) == disc  # stored whole, under one key
    assert side.action_names == tuple(DOCK)
    assert side.spec.augment["mirror"]["negate"] == ["phi", "alpha"]
    assert reader.metadata["episodes"]["2"] == {
        "source_file": None,  # not ingested from a recording
        "file_episode": None,
        "source_episode": 2,
        "source_dataset": str(src),
        "transform": "identity",
        "params": {},
        "augmented": False,
        "origin": "recording",
    }
    cov = json.loads((coverage_dir_for(out) / "coverage.json").read_text())
    assert cov["cells_visited"] == len(np.unique(index))
    n_cells = disc.n_states  # 2475: the paper's 1960 plus the absent values
    assert cov["fraction_visited"] == pytest.approx(len(np.unique(index)) / n_cells, abs=1e-6)
    assert (coverage_dir_for(out) / "coverage.png").read_bytes()[:4] == b"\x89PNG"
    assert result.coverage["n_frames"] == 30


def test_discretize_lerobot_fixture_video_carries_camera(tmp_path: Path) -> None:
    src = copy_fixture("video", tmp_path)
    out = tmp_path / "disc"
    discretize_dataset(src, out, "dock-forward", coverage=False)
    reader = DatasetReader(out)
    assert reader.info.features["observation.images.head"].dtype == "video"
    got = _frames(out, "observation.images.head").astype(float)
    want = _frames(src, "observation.images.head").astype(float)
    assert got.shape == want.shape == (30, 48, 64, 3)
    assert np.abs(got - want).mean() < 6.0
    assert not coverage_dir_for(out).exists()


def test_drop_policy_shrinks_episode_and_folds_reward(tmp_path: Path) -> None:
    # episode 0: last two frames have d < 15 (dropped); episode 1: all frames dropped
    ep0 = ramp(14)  # d = 44 ... 11.5
    ep1 = np.array([[50.0, 0.0, 0.0], [60.0, 0.0, 0.0]])
    src = forward_dataset(tmp_path / "src", [ep0, ep1, ramp(3)], tasks=["a", "b", "c"])
    out = tmp_path / "out"
    result = discretize_dataset(src, out, _spec(out_of_range="drop"))
    assert result.dropped_frames == 2 + 2
    assert result.dropped_episodes == [1]
    reader = DatasetReader(out)
    assert [e.length for e in reader.episodes] == [12, 3]
    first = reader.episode(0).frames
    assert first["next.reward"][:, 0].tolist() == [0.0] * 11 + [1.0]
    assert first["next.done"][:, 0].tolist() == [False] * 11 + [True]
    np.testing.assert_allclose(first["observation.state"], ep0[:12], rtol=1e-6)
    np.testing.assert_allclose(first["timestamp"][:, 0], np.arange(12) / 5, atol=1e-6)
    assert [e.tasks for e in reader.episodes] == [["a"], ["c"]]
    side = reader.sidecar
    assert side.episodes[1].source_episode == 2
    assert side.runs["discretize"]["dropped_episodes"] == [1]
    assert side.runs["discretize"]["dropped_frames"] == 4


def test_drop_frames_middle_reward_goes_to_previous_kept() -> None:
    frames = {
        "next.reward": np.array([[0.0], [0.0], [1.0], [0.0]]),
        "x": np.arange(4).reshape(4, 1),
    }
    out = drop_frames(frames, np.array([True, True, False, True]))
    assert out is not None
    assert out["next.reward"][:, 0].tolist() == [0.0, 1.0, 0.0]
    assert out["x"][:, 0].tolist() == [0, 1, 3]
    assert drop_frames(frames, np.zeros(4, bool)) is None


def test_everything_dropped_is_an_error_and_writes_nothing(tmp_path: Path) -> None:
    src = forward_dataset(tmp_path / "src", [np.array([[90.0, 0.0, 0.0]])])
    out = tmp_path / "out"
    with pytest.raises(SpecError, match="every frame was dropped"):
        discretize_dataset(src, out, _spec(out_of_range="drop"))
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["src"]


def test_error_policy_names_dataset_and_episode(tmp_path: Path) -> None:
    src = forward_dataset(tmp_path / "src", [ramp(3), ramp(14)])
    out = tmp_path / "out"
    with pytest.raises(SpecError, match=r"src: episode 1: discretizer: d: value 14\.0 outside"):
        discretize_dataset(src, out, _spec(out_of_range="error"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["src"]


@pytest.mark.parametrize(
    ("override", "match"),
    [
        (
            {"feature": "observation.pose"},
            r"test-spec\.toml .*variables\[0\]\.feature: 'observation\.pose' is not",
        ),
        ({"component": "dist"}, r"variables\[0\]\.component: 'dist' is not a component of"),
    ],
)
def test_spec_not_matching_dataset_raises_before_writing(
    tmp_path: Path, override: dict[str, str], match: str
) -> None:
    src = forward_dataset(tmp_path / "src", [ramp(3)], images=False)
    out = tmp_path / "out"
    with pytest.raises(SpecError, match=match):
        discretize_dataset(src, out, _spec(**override))
    assert not out.exists()


def test_dataset_action_missing_from_map_raises(tmp_path: Path) -> None:
    src = forward_dataset(
        tmp_path / "src", [ramp(3)], [[0, 1, 1]], action_names=["F", "JUMP"], images=False
    )
    with pytest.raises(SpecError, match=r"actions\.names: dataset action 'JUMP' is missing"):
        discretize_dataset(src, tmp_path / "out", "dock-forward")


def test_dataset_action_names_are_mapped_by_name(tmp_path: Path) -> None:
    names = ["TR", "TL", "R", "L", "B", "F"]
    src = forward_dataset(
        tmp_path / "src", [ramp(3)], [[0, 5, 2]], action_names=names, images=False
    )
    discretize_dataset(src, tmp_path / "out", "dock-forward", coverage=False)
    assert _frames(tmp_path / "out", ACTION_INDEX)[:, 0].tolist() == [5, 0, 3]


def test_action_index_out_of_range_raises(tmp_path: Path) -> None:
    src = forward_dataset(tmp_path / "src", [ramp(2)], [[0, 7]], images=False)
    with pytest.raises(SpecError, match=r"episode 0: action: action index 7 outside"):
        discretize_dataset(src, tmp_path / "out", "dock-forward")


def test_continuous_commands_map_to_nearest_prototype(tmp_path: Path) -> None:
    cmds = np.array([[1.0, 0.05], [-0.9, 0.0], [0.1, 0.8]])
    src = forward_dataset(
        tmp_path / "src",
        [ramp(3)],
        [cmds],
        action_feature=Feature("float32", (2,), ["vx", "wz"]),
        images=False,
    )
    raw = load_preset("dock-forward").to_dict()
    raw["actions"]["prototypes"] = {"F": [1, 0], "B": [-1, 0], "TL": [0, 1], "TR": [0, -1]}
    discretize_dataset(src, tmp_path / "out", SpecBundle.from_dict(raw), coverage=False)
    assert _frames(tmp_path / "out", ACTION_INDEX)[:, 0].tolist() == [0, 1, 4]
    del raw["actions"]["prototypes"]
    with pytest.raises(SpecError, match=r"actions\.prototypes: 'action' holds continuous"):
        discretize_dataset(src, tmp_path / "out2", SpecBundle.from_dict(raw, "s.toml"))


def test_absent_flag_and_nan_map_to_absent_bin(tmp_path: Path) -> None:
    st = np.array([[20.0, 20.0, 1.5], [np.nan, 30.0, 1.6], [25.0, 14.0, 1.7]])
    states = st  # size_left, size_right, head_pan
    src = tmp_path / "src"
    from dockrl.datasets.lerobot.writer import write_dataset

    feats = {
        "observation.state": Feature("float32", (3,), ["size_left", "size_right", "head_pan"]),
        "observation.detected": Feature("int64", (2,), ["left", "right"]),
        "action": Feature("int64", (1,), DOCK),
        "next.reward": Feature("float32", (1,)),
    }
    cols = {
        "observation.state": states.astype(np.float32),
        "observation.detected": np.array([[1, 1], [1, 1], [1, 0]]),
        "action": np.array([[0], [2], [4]]),
        "next.reward": np.array([[0.0], [0.0], [1.0]], np.float32),
    }
    write_dataset(src, [(cols, "dock backward")], fps=5, features=feats)
    raw = load_preset("dock-backward").to_dict()
    raw["variables"][1]["absent_flag"] = {
        "feature": "observation.detected",
        "component": "right",
        "absent_when": 0,
    }
    discretize_dataset(src, tmp_path / "out", SpecBundle.from_dict(raw), coverage=False)
    bins = _frames(tmp_path / "out", STATE_BINS)
    assert bins[:, 0].tolist() == [2, 10, 4]  # NaN -> absent (10)
    assert bins[:, 1].tolist() == [2, 6, 10]  # flag 0 -> absent even though 14.0 is in range


def test_output_checks(tmp_path: Path) -> None:
    src = forward_dataset(tmp_path / "src", [ramp(2)], images=False)
    with pytest.raises(DatasetError, match="output is the source dataset"):
        discretize_dataset(src, src, "dock-forward")
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "x").write_text("x")
    with pytest.raises(OutputExistsError, match=r"busy: already exists \(pass overwrite=True"):
        discretize_dataset(src, tmp_path / "busy", "dock-forward")
    discretize_dataset(src, tmp_path / "busy", "dock-forward", overwrite=True, coverage=False)
    assert DatasetReader(tmp_path / "busy").num_frames == 2


def test_rediscretize_replaces_discrete_columns(tmp_path: Path) -> None:
    src = forward_dataset(tmp_path / "src", [ramp(4)], images=False)
    discretize_dataset(src, tmp_path / "a", "dock-forward", coverage=False)
    raw = load_preset("dock-forward").to_dict()
    raw["variables"] = raw["variables"][:2]
    discretize_dataset(tmp_path / "a", tmp_path / "b", SpecBundle.from_dict(raw), coverage=False)
    reader = DatasetReader(tmp_path / "b")
    assert reader.info.features[STATE_BINS].shape == (2,)
    assert reader.metadata["spec"]["variables"][1]["name"] == "phi"
    assert len(reader.metadata["spec"]["variables"]) == 2


def test_load_demonstration_arrays(tmp_path: Path) -> None:
    src = forward_dataset(tmp_path / "src", [ramp(4), ramp(6, 1)], images=False)
    out = tmp_path / "out"
    discretize_dataset(src, out, "dock-forward", coverage=False)
    demos = load_demonstration_arrays(out)
    assert [d.episode_index for d in demos] == [0, 1]
    assert [len(d) for d in demos] == [4, 6]
    disc = load_preset("dock-forward").discretizer
    np.testing.assert_array_equal(demos[1].bins, disc.transform(ramp(6, 1))[0])
    assert demos[1].actions.tolist() == [0, 1, 2, 3, 4, 5]
    assert demos[0].rewards.tolist() == [0.0, 0.0, 0.0, 1.0]
    meta_path = out / "meta" / "dockrl.json"
    meta = json.loads(meta_path.read_text())
    meta["episodes"]["1"]["augmented"] = True
    meta_path.write_text(json.dumps(meta))
    assert [d.episode_index for d in load_demonstration_arrays(out, include_augmented=False)] == [0]
    with pytest.raises(NotDiscretizedError, match=r"spec: missing, dataset is not discretized"):
        load_demonstration_arrays(src)


@pytest.mark.slow
@pytest.mark.interop
def test_discretized_and_augmented_datasets_load_in_lerobot(
    lerobot_py: str, tmp_path: Path
) -> None:

    from dockrl.pipeline.stages.augment import augment_dataset

    src = copy_fixture("video", tmp_path)
    disc = tmp_path / "disc"
    discretize_dataset(src, disc, "dock-forward", coverage=False)
    aug = tmp_path / "aug"
    augment_dataset(disc, aug, mirror=True)
    noisy = tmp_path / "noisy"  # noise copies: episodes reference the source's video segments
    augment_dataset(disc, noisy, noise=1.0, copies=2)
    roots = (disc, aug, noisy)
    jobs = [["load", str(root), str(tmp_path / f"loaded-{root.name}")] for root in roots]
    run_probe_batch(lerobot_py, jobs, tmp_path)
    assert len(DatasetReader(noisy).episodes) == 9
    for root in roots:
        got = np.load(tmp_path / f"loaded-{root.name}" / "frames.npz")
        meta = json.loads((tmp_path / f"loaded-{root.name}" / "meta.json").read_text())
        reader = DatasetReader(root)
        assert meta["num_episodes"] == reader.num_episodes
        assert meta["video_keys"] == ["observation.images.head"]
        for key in (STATE_BINS, STATE_INDEX, ACTION_INDEX, "observation.state"):
            want = _frames(root, key)
            np.testing.assert_array_equal(got[key].reshape(want.shape), want, err_msg=key)
        assert got[STATE_BINS].dtype == np.int64 and got[ACTION_INDEX].dtype == np.int64
        assert (
            np.abs(
                got["observation.images.head"].astype(float)
                - _frames(root, "observation.images.head").astype(float)
            ).mean()
            < 6.0
        )


def test_h264_source_is_reencoded_as_h264(tmp_path: Path) -> None:
    from dockrl.datasets.lerobot.video import VideoConfig
    from dockrl.datasets.lerobot.writer import write_dataset
    from tests.pipeline.stages.discretize_support import H, W, image

    feats = {
        "observation.state": Feature("float32", (3,), ["d", "phi", "alpha"]),
        "action": Feature("int64", (1,), ["action_index"]),
        "observation.images.head": Feature("video", (H, W, 3), ["height", "width", "channels"]),
    }
    cols = {
        "observation.state": ramp(4).astype(np.float32),
        "action": np.zeros((4, 1), np.int64),
        "observation.images.head": np.stack([image(0, k) for k in range(4)]),
    }
    src = write_dataset(
        tmp_path / "src",
        [(cols, "t")],
        fps=5,
        features=feats,
        video=VideoConfig(codec="libx264", preset="ultrafast"),
    )
    discretize_dataset(src, tmp_path / "out", "dock-forward", coverage=False)
    info = DatasetReader(tmp_path / "out").info.features["observation.images.head"].info
    assert info is not None and info["video.codec"] == "h264"


def test_output_metadata_keeps_the_source_sidecar_and_rewrites_its_own_keys() -> None:
    from types import SimpleNamespace

    from dockrl.datasets.lerobot.sidecar import EpisodeProvenance, Sidecar
    from dockrl.datasets.spec.discretizer import load_preset

    bundle = load_preset("dock-forward")
    source = {
        "ingest": {"topic_map": {"fps": 2}, "report": {"files": 1}},
        "discretizer": load_preset("gridworld-25").discretizer.to_dict(),
        "actions": ["UP", "DOWN", "LEFT", "RIGHT"],
        "episodes": {"0": {"source_file": "a.mcap", "file_episode": 3}},
        "lineage": {"revision": "x"},
        "other_writer": [1],
    }  # a version-1 sidecar
    reader = SimpleNamespace(sidecar=Sidecar.from_dict(source))
    eps = {0: EpisodeProvenance(source_file="a.mcap", file_episode=3, source_episode=0)}
    meta = output_metadata(reader, bundle, Path("src"), 2, ("augment", {"n": 2}), eps)  # type: ignore[arg-type]
    assert meta["topic_map"] == {"fps": 2} and meta["runs"]["ingest"] == {"files": 1}
    assert meta["runs"]["augment"] == {"n": 2} and meta["other_writer"] == [1]
    assert meta["episodes"]["0"]["source_file"] == "a.mcap"
    assert meta["spec"] == bundle.to_dict()  # the new spec replaces the source's
    assert "discretizer" not in meta and "actions" not in meta and "lineage" not in meta
    with pytest.raises(SpecError, match=r"^src: every frame was dropped"):
        output_metadata(reader, bundle, Path("src"), 0, ("discretize", {}), {})  # type: ignore[arg-type]


# --- pixels are never decoded unless they change ------------------------------------
VIDEO = "observation.images.head"


def _video_columns(reader: DatasetReader) -> list[dict[str, float]]:
    return [e.videos[VIDEO] for e in reader.episodes]


def test_discretize_hard_links_videos_and_decodes_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from tests.pipeline.stages.discretize_support import forbid_pixel_work

    src = forward_dataset(tmp_path / "raw", [ramp(5), ramp(4, 1)], video=True)
    before = tree_hashes(src)
    forbid_pixel_work(monkeypatch)
    out = tmp_path / "disc"
    discretize_dataset(src, out, "dock-forward", coverage=False)
    assert tree_hashes(src) == before
    s_reader, o_reader = DatasetReader(src), DatasetReader(out)
    videos = sorted(p.relative_to(src) for p in (src / "videos").rglob("*.mp4"))
    assert videos == sorted(p.relative_to(out) for p in (out / "videos").rglob("*.mp4"))
    for rel in videos:
        assert (out / rel).stat().st_ino == (src / rel).stat().st_ino  # same file system: a link
    assert _video_columns(o_reader) == _video_columns(s_reader)
    for i in range(2):
        assert o_reader.episode_stats(i)[VIDEO].keys() == s_reader.episode_stats(i)[VIDEO].keys()
        for name, value in s_reader.episode_stats(i)[VIDEO].items():
            np.testing.assert_array_equal(o_reader.episode_stats(i)[VIDEO][name], value)
    for name, value in s_reader.stats[VIDEO].items():
        np.testing.assert_array_equal(o_reader.stats[VIDEO][name], value, err_msg=name)
    hists = o_reader.episode_histograms(1)
    assert hists is not None
    np.testing.assert_array_equal(hists[VIDEO].counts, s_reader.compute_histogram(1, VIDEO).counts)
    monkeypatch.undo()
    np.testing.assert_array_equal(_frames(out, VIDEO), _frames(src, VIDEO))


def test_discretize_copies_pixel_stats_of_a_source_without_histograms(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from tests.pipeline.stages.discretize_support import forbid_pixel_work

    src = copy_fixture("video", tmp_path)  # written by lerobot: no stored histograms
    forbid_pixel_work(monkeypatch)
    out = tmp_path / "disc"
    discretize_dataset(src, out, "dock-forward", coverage=False)
    s_reader, o_reader = DatasetReader(src), DatasetReader(out)
    assert o_reader.episode_histograms(0) is None
    for name, value in s_reader.stats[VIDEO].items():
        np.testing.assert_array_equal(o_reader.stats[VIDEO][name], value, err_msg=name)
    np.testing.assert_array_equal(
        o_reader.episode_stats(2)[VIDEO]["q50"], s_reader.episode_stats(2)[VIDEO]["q50"]
    )
    assert _video_columns(o_reader) == _video_columns(s_reader)


def test_discretize_reencodes_only_the_episode_that_lost_frames(tmp_path: Path) -> None:
    from dockrl.datasets.lerobot.stats import ImageHistogram

    # episode 1's last two frames have d < 15 and are dropped; episode 0 is kept whole
    src = forward_dataset(tmp_path / "raw", [ramp(5), ramp(14)], video=True)
    out = tmp_path / "disc"
    result = discretize_dataset(src, out, _spec(out_of_range="drop"), coverage=False)
    assert result.dropped_frames == 2
    s_reader, o_reader = DatasetReader(src), DatasetReader(out)
    assert o_reader.episodes[0].videos[VIDEO] == s_reader.episodes[0].videos[VIDEO]
    span = o_reader.episodes[1].videos[VIDEO]
    assert span["file_index"] == 1 and span["from_timestamp"] == 0.0  # a new file, re-encoded
    kept = s_reader.episode(1).frames[VIDEO][:12]
    got = o_reader.episode(1).frames[VIDEO]
    assert got.shape == kept.shape and np.abs(got.astype(float) - kept).mean() < 6.0
    want = s_reader.compute_histogram(0, VIDEO)
    part = ImageHistogram()
    for frame in kept:
        part.add(frame)
    np.testing.assert_array_equal(o_reader.episode_stats(1)[VIDEO]["q50"], part.stats()["q50"])
    want.merge(part)
    for name, value in want.stats().items():
        np.testing.assert_allclose(o_reader.stats[VIDEO][name], value, err_msg=name)


def test_importing_the_stage_leaves_matplotlib_alone() -> None:
    # the coverage counts are data code (dockrl.evaluation.visits): importing the
    # stage neither imports pyplot nor switches the process's matplotlib backend
    import subprocess
    import sys

    code = (
        "import sys, dockrl.pipeline.stages.discretize, dockrl.pipeline.stages.coverage; "
        "print('matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"

"""Tests of dockrl.datasets.lerobot.merge: episodes in order, no re-encode, exact statistics."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.hub.merge import commit_merged, resolve_inputs
from dockrl.datasets.hub.store import Hub
from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.merge import merge_datasets
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.sidecar import EpisodeProvenance
from dockrl.datasets.lerobot.stats import ImageHistogram
from dockrl.datasets.lerobot.video import VideoConfig
from dockrl.datasets.lerobot.writer import write_dataset
from dockrl.errors import DatasetError
from tests.pipeline.stages.discretize_support import FIXTURES, forbid_pixel_work

CAM = "observation.images.head"
H, W = 12, 16
X264 = VideoConfig(codec="libx264", preset="ultrafast")


def _features(names: list[str] | None = None, cam: str = "video") -> dict[str, Feature]:
    return {
        "observation.state": Feature("float32", (2,), ["x", "y"]),
        "action": Feature("int64", (1,), names or ["UP", "DOWN"]),
        CAM: Feature(cam, (H, W, 3)),
    }


def _image(e: int, k: int) -> np.ndarray:
    img = np.zeros((H, W, 3), np.uint8)
    img[..., 0] = 17 * e + 3 * k
    img[2:6, k % 10 : k % 10 + 4, 1] = 250
    return img


def _episodes(first: int, lengths: list[int], tasks: list[str]) -> list[tuple[dict, str]]:
    out = []
    for j, n in enumerate(lengths):
        e = first + j
        out.append(
            (
                {
                    "observation.state": np.stack([np.arange(n) + 10.0 * e, -np.arange(n)], -1),
                    "action": (np.arange(n) + e) % 2,
                    CAM: np.stack([_image(e, k) for k in range(n)]),
                },
                tasks[j],
            )
        )
    return out


def _write(root: Path, first: int, lengths: list[int], tasks: list[str], **kw: object) -> Path:
    kw.setdefault("video", X264)
    kw.setdefault("features", _features())
    kw.setdefault("fps", 5)
    return write_dataset(root, _episodes(first, lengths, tasks), **kw)  # type: ignore[arg-type]


def test_merge_keeps_order_reuses_video_and_matches_a_single_write(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    a = _write(tmp_path / "a", 0, [4, 3], ["pick", "place"])
    b = _write(tmp_path / "b", 2, [5], ["place"], metadata={"episodes": {"0": {"x": 1}}})
    whole = _write(tmp_path / "whole", 0, [4, 3, 5], ["pick", "place", "place"])
    forbid_pixel_work(monkeypatch)
    result = merge_datasets([a, b], tmp_path / "m", names=["A", "B"])
    monkeypatch.undo()
    assert (result.n_episodes, result.n_frames) == (3, 12)
    m, w = DatasetReader(tmp_path / "m"), DatasetReader(whole)
    assert m.tasks == ["pick", "place"] == w.tasks
    for key in ("observation.state", "action", "index", "episode_index", "task_index"):
        assert m.table([key]).column(key).to_pylist() == w.table([key]).column(key).to_pylist()
    # statistics: exactly those of one write of the same episodes
    for key, stats in w.stats.items():
        for name, value in stats.items():
            np.testing.assert_allclose(m.stats[key][name], value, err_msg=f"{key} {name}")
    for i in range(3):
        for name, value in w.episode_stats(i)[CAM].items():
            np.testing.assert_array_equal(m.episode_stats(i)[CAM][name], value)
    # video: b's file adopted as the output's file 1, byte-identical, segment times kept
    assert [e.videos[CAM]["file_index"] for e in m.episodes] == [0, 0, 1]
    assert m.episodes[2].videos[CAM]["from_timestamp"] == 0.0
    linked = tmp_path / "m" / m.info.video_file(CAM, 0, 1)
    assert linked.stat().st_ino == (b / m.info.video_file(CAM, 0, 0)).stat().st_ino
    np.testing.assert_array_equal(m.episode(2).frames[CAM], DatasetReader(b).episode(0).frames[CAM])
    eps = m.sidecar.episodes
    assert eps[0] == EpisodeProvenance(source_dataset="A", source_episode=0)
    assert eps[2] == EpisodeProvenance(source_dataset="B", source_episode=0, extra={"x": 1})
    assert [s["dataset"] for s in m.sidecar.runs["merge"]["sources"]] == ["A", "B"]


def test_merge_of_lerobot_written_datasets_counts_pixels_exactly(tmp_path: Path) -> None:
    src = FIXTURES / "video"
    merge_datasets([src, src], tmp_path / "m")
    m, s = DatasetReader(tmp_path / "m"), DatasetReader(src)
    assert m.num_episodes == 2 * s.num_episodes
    hist = ImageHistogram()
    for i in range(s.num_episodes):
        for frame in s.episode(i).frames[CAM]:
            hist.add(frame)
            hist.add(frame)
    for name, value in hist.stats().items():
        np.testing.assert_allclose(m.stats[CAM][name], value, err_msg=name)
    assert len(list((tmp_path / "m" / "videos").rglob("*.mp4"))) == 1  # one file, adopted once


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"fps": 10}, r"b: .*info\.json: fps: 10 differs from 5"),
        ({"features": _features(["UP", "LEFT"])}, r"features\.action\.names: \['UP', 'LEFT'\]"),
        ({"features": _features(cam="image")}, r"features\.observation\.images\.head\.dtype"),
        ({"video": VideoConfig()}, r"features\.observation\.images\.head\.info\.video\.codec"),
        ({"metadata": {"actions": ["A"]}}, r"b: meta/dockrl\.json: actions: differs from"),
    ],
)
def test_mismatches_are_one_line_errors_naming_the_field(
    tmp_path: Path, change: dict[str, object], match: str
) -> None:
    a = _write(tmp_path / "a", 0, [3], ["t"])
    kw = {"video": X264, "features": _features(), "fps": 5, **change}
    b = write_dataset(tmp_path / "b", _episodes(1, [3], ["t"]), **kw)  # type: ignore[arg-type]
    with pytest.raises(DatasetError, match=match) as err:
        merge_datasets([a, b], tmp_path / "m", names=["a", "b"])
    assert "\n" not in str(err.value)
    assert not (tmp_path / "m").exists()


def test_merge_refuses_to_write_over_an_input(tmp_path: Path) -> None:
    a = _write(tmp_path / "a", 0, [3], ["t"])
    with pytest.raises(DatasetError, match=r"output is the input"):
        merge_datasets([a, a], a, overwrite=True)
    with pytest.raises(DatasetError, match=r"no input dataset"):
        merge_datasets([], tmp_path / "m")


def test_commit_has_every_input_as_a_parent(tmp_path: Path) -> None:
    hub = Hub(tmp_path / "hub")
    a = _write(tmp_path / "a", 0, [3], ["t"])
    b = _write(tmp_path / "b", 1, [2], ["t"])
    rev_a = hub.commit("lab/all", a, message="a")
    specs = [rev_a.spec, str(b)]
    inputs = resolve_inputs(specs, hub)
    merge_datasets([p for _, p, _ in inputs], tmp_path / "m", names=specs)
    rev = commit_merged(hub, "lab/all", tmp_path / "m", inputs, message="merge")
    assert rev.parents[0] == rev_a.id and len(rev.parents) == 2
    imported = hub.resolve(f"lab/all@{rev.parents[1]}")
    assert imported.stage == "merge-source" and imported.parents == ()
    assert rev.stage == "merge" and rev.inputs["input-1"] == str(b.resolve())
    assert hub.resolve("lab/all").id == rev.id
    meta = json.loads((hub.materialize(rev.spec) / "meta/dockrl.json").read_text())
    assert meta["episodes"]["1"]["source_dataset"] == str(b)

"""Tests of dockrl.pipeline.stages.augment: mirror, perception noise, provenance,
source untouched."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dockrl.datasets.lerobot.info import Feature
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.lerobot.writer import write_dataset
from dockrl.datasets.spec.discretizer import SpecBundle, load_preset
from dockrl.errors import NotDiscretizedError, SpecError
from dockrl.pipeline.stages.augment import (
    augment_dataset,
    mirror_frames,
    noise_frames,
    parse_mirror,
    resolve_noise,
)
from dockrl.pipeline.stages.binding import bind_spec
from dockrl.pipeline.stages.discretize import (
    ACTION_INDEX,
    STATE_BINS,
    discretize_dataset,
    load_demonstration_arrays,
)
from tests.pipeline.stages.discretize_support import DOCK, forward_dataset, ramp, tree_hashes


@pytest.fixture
def discretized(tmp_path: Path) -> Path:
    src = forward_dataset(tmp_path / "raw", [ramp(5), ramp(4, 1)], tasks=["t0", "t1"])
    out = tmp_path / "disc"
    discretize_dataset(src, out, "dock-forward", coverage=False)
    return out


def _episode(root: Path, i: int) -> dict[str, np.ndarray]:
    return DatasetReader(root).episode(i).frames


def test_mirror_twice_is_identity(discretized: Path) -> None:
    reader = DatasetReader(discretized)
    bundle = load_preset("dock-forward")
    binding = bind_spec(bundle, reader)
    spec = parse_mirror(bundle)
    frames = reader.episode(0).frames
    once = mirror_frames(frames, binding, spec)
    assert not np.array_equal(once["observation.state"], frames["observation.state"])
    twice = mirror_frames(once, binding, spec)
    for key, value in frames.items():
        np.testing.assert_array_equal(twice[key], value, err_msg=key)


def test_mirror_swaps_components_and_reflects_and_is_involution() -> None:
    raw = load_preset("dock-backward").to_dict()
    raw["augment"] = {
        "mirror": {
            "swap_components": [["size_left", "size_right"]],
            "reflect": {"head_pan": math.radians(95.0)},
            "swap": [["L", "R"], ["TL", "TR"]],
        }
    }
    bundle = SpecBundle.from_dict(raw)
    feats = {
        "observation.state": Feature("float32", (3,), ["size_left", "size_right", "head_pan"]),
        "action": Feature("int64", (1,), ["action_index"]),
    }

    class _Reader:  # just what bind_spec reads
        info = type("I", (), {"features": feats})()
        root = Path("mem")

    binding = bind_spec(bundle, _Reader())  # type: ignore[arg-type]
    spec = parse_mirror(bundle)
    frames: dict[str, Any] = {
        "observation.state": np.array([[20.0, np.nan, 1.5]], np.float32),
        "action": np.array([[2]]),
    }
    once = mirror_frames(frames, binding, spec)
    got = once["observation.state"][0]
    assert math.isnan(got[0]) and got[1] == 20.0
    assert got[2] == pytest.approx(2 * math.radians(95) - 1.5, abs=1e-6)
    assert once["action"][0, 0] == 3  # L -> R
    twice = mirror_frames(once, binding, spec)
    np.testing.assert_allclose(twice["observation.state"], frames["observation.state"], atol=1e-6)


def test_augment_mirror_and_noise_with_provenance(discretized: Path, tmp_path: Path) -> None:
    before = tree_hashes(discretized)
    out = tmp_path / "aug"
    result = augment_dataset(discretized, out, mirror=True, noise=1.0, copies=2, seed=7)
    assert tree_hashes(discretized) == before  # source byte-identical
    # per source episode: original, mirror, 2 noise, 2 mirror+noise
    assert result.n_episodes == 12 and result.n_augmented == 10
    assert result.transforms == {"identity": 2, "mirror": 2, "noise": 4, "mirror+noise": 4}
    reader = DatasetReader(out)
    eps = reader.metadata["episodes"]
    assert [eps[str(i)]["transform"] for i in range(6)] == [
        "identity", "mirror", "noise", "noise", "mirror+noise", "mirror+noise",
    ]  # fmt: skip
    assert [eps[str(i)]["source_episode"] for i in range(12)] == [0] * 6 + [1] * 6
    assert eps["0"]["augmented"] is False and eps["1"]["augmented"] is True
    # not ingested: no recording to name (augment no longer writes its input path there)
    assert all(e["source_file"] is None for e in eps.values())
    assert eps["3"]["params"] == {
        "sigma": {"d": 0.5, "phi": 0.3, "alpha": 0.01},
        "seed": 7,
        "copy": 1,
    }
    assert eps["1"]["params"]["swap"] == [["L", "R"], ["TL", "TR"]]
    src0 = _episode(discretized, 0)
    mir = _episode(out, 1)
    np.testing.assert_array_equal(_episode(out, 0)["observation.state"], src0["observation.state"])
    np.testing.assert_array_equal(mir["observation.state"][:, 0], src0["observation.state"][:, 0])
    np.testing.assert_array_equal(
        mir["observation.state"][:, 1:], -src0["observation.state"][:, 1:]
    )
    swap = np.array([0, 1, 3, 2, 5, 4])
    np.testing.assert_array_equal(mir["action"], swap[src0["action"]])
    np.testing.assert_array_equal(mir[ACTION_INDEX], swap[src0[ACTION_INDEX]])
    np.testing.assert_array_equal(
        mir["observation.images.head"], src0["observation.images.head"][:, :, ::-1]
    )
    disc = load_preset("dock-forward").discretizer
    np.testing.assert_array_equal(mir[STATE_BINS], disc.transform(mir["observation.state"])[0])
    noisy = _episode(out, 2)
    diff = noisy["observation.state"] - src0["observation.state"]
    assert np.all(np.abs(diff[:, 0]) > 0) and np.all(np.abs(diff[:, 0]) < 5 * 0.5)
    np.testing.assert_array_equal(noisy[STATE_BINS], disc.transform(noisy["observation.state"])[0])
    np.testing.assert_array_equal(noisy["action"], src0["action"])
    assert reader.episodes[1].tasks == ["t0"] and reader.episodes[7].tasks == ["t1"]
    originals = load_demonstration_arrays(reader, include_augmented=False)
    assert [d.episode_index for d in originals] == [0, 6]
    assert len(load_demonstration_arrays(reader)) == 12


def test_noise_is_seeded_and_order_independent(discretized: Path, tmp_path: Path) -> None:
    a = augment_dataset(discretized, tmp_path / "a", noise={"d": 1.0}, copies=2, seed=3)
    augment_dataset(discretized, tmp_path / "b", noise={"d": 1.0}, copies=2, seed=3)
    augment_dataset(discretized, tmp_path / "c", noise={"d": 1.0}, copies=2, seed=4)
    assert a.n_episodes == 6
    for i in range(6):
        sa = _episode(tmp_path / "a", i)["observation.state"]
        np.testing.assert_array_equal(sa, _episode(tmp_path / "b", i)["observation.state"])
        if i % 3:
            assert not np.array_equal(sa, _episode(tmp_path / "c", i)["observation.state"])
            # only d is jittered
            src = _episode(discretized, i // 3)["observation.state"]
            np.testing.assert_array_equal(sa[:, 1:], src[:, 1:])


def test_noise_frames_statistics() -> None:
    bundle = SpecBundle.from_dict(
        {
            "variables": [{"name": "d", "range": [0, 100], "bins": 10}],
            "actions": {"names": ["F"]},
        }
    )
    feats = {"observation.state": Feature("float32", (1,), ["d"]), "action": Feature("int64", (1,))}

    class _Reader:
        info = type("I", (), {"features": feats})()
        root = Path("mem")

    binding = bind_spec(bundle, _Reader())  # type: ignore[arg-type]
    frames = {"observation.state": np.full((20000, 1), 50.0, np.float32)}
    frames["observation.state"][0, 0] = np.nan
    out = noise_frames(frames, binding, {"d": 2.0}, np.random.default_rng(0))
    vals = out["observation.state"][1:, 0]
    assert abs(vals.mean() - 50.0) < 0.1 and abs(vals.std() - 2.0) < 0.1
    assert math.isnan(out["observation.state"][0, 0])
    assert frames["observation.state"][1, 0] == 50.0  # input not modified


def test_augment_raw_dataset_with_spec(tmp_path: Path) -> None:
    src = forward_dataset(tmp_path / "raw", [ramp(3)], images=False)
    out = tmp_path / "aug"
    augment_dataset(src, out, spec="dock-forward", mirror=True)
    reader = DatasetReader(out)
    assert STATE_BINS in reader.info.features
    assert reader.sidecar.action_names == tuple(DOCK)
    assert reader.metadata["spec"]["actions"]["names"] == DOCK  # the whole spec, stored once
    assert reader.num_episodes == 2


def test_resolve_noise() -> None:
    bundle = load_preset("dock-forward")
    assert resolve_noise(bundle, 0.5) == {"d": 0.25, "phi": 0.15, "alpha": 0.005}
    assert resolve_noise(bundle, {"alpha": 0.02}) == {"alpha": 0.02}
    assert resolve_noise(bundle, None) == {}
    # library errors name the parameter (noise), never the CLI flag
    with pytest.raises(SpecError, match=r"^noise: expected a number or a mapping"):
        resolve_noise(bundle, "alpha=0.02")  # type: ignore[arg-type]
    with pytest.raises(SpecError, match=r"^noise\.d: expected a number, got 'x'"):
        resolve_noise(bundle, {"d": "x"})  # type: ignore[dict-item]
    with pytest.raises(SpecError, match=r"^noise\.sigma: 'beta': not a variable"):
        resolve_noise(bundle, {"beta": 1.0})
    with pytest.raises(SpecError, match=r"^noise\.sigma\.d: must be a finite number >= 0"):
        resolve_noise(bundle, {"d": -1.0})
    with pytest.raises(SpecError, match=r"preset gridworld-25: augment\.noise\.sigma: missing"):
        resolve_noise(load_preset("gridworld-25"), 1.0)


def _bundle_with_mirror(mirror: dict[str, Any]) -> SpecBundle:
    raw = load_preset("dock-forward").to_dict()
    raw["augment"] = {"mirror": mirror}
    return SpecBundle.from_dict(raw, "m.toml")


@pytest.mark.parametrize(
    ("mirror", "match"),
    [
        ({"negate": ["beta"]}, r"m\.toml: augment\.mirror\.negate: 'beta': not a variable"),
        ({"swap": [["L", "UP"]]}, r"augment\.mirror\.swap: 'UP': not in the action map"),
        ({"swap": [["L"]]}, r"augment\.mirror\.swap: \['L'\]: needs exactly two"),
        ({"reflect": {"d": "x"}}, r"augment\.mirror\.reflect\.d: must be a number"),
        ({"flip": True}, r"augment\.mirror\.flip: unknown key"),
        ({"images": 1}, r"augment\.mirror\.images: must be true or false"),
        ({"negate": "phi"}, r"augment\.mirror\.negate: must be a list of names"),
    ],
)
def test_bad_mirror_specs(mirror: dict[str, Any], match: str) -> None:
    with pytest.raises(SpecError, match=match):
        parse_mirror(_bundle_with_mirror(mirror))


def test_augment_errors_write_nothing(discretized: Path, tmp_path: Path) -> None:
    out = tmp_path / "aug"
    with pytest.raises(SpecError, match="nothing to do: give mirror and/or noise"):
        augment_dataset(discretized, out)
    with pytest.raises(SpecError, match=r"augment\.mirror: missing"):
        augment_dataset(discretized, out, spec=_no_mirror_bundle(), mirror=True)
    with pytest.raises(SpecError, match=r"^copies: must be a positive integer"):
        augment_dataset(discretized, out, noise=1.0, copies=0)
    raw = forward_dataset(tmp_path / "raw2", [ramp(2)], images=False)
    with pytest.raises(NotDiscretizedError, match=r"raw2: meta/dockrl\.json: spec: missing, dat"):
        augment_dataset(raw, out, mirror=True)
    assert not out.exists()


def _no_mirror_bundle() -> SpecBundle:
    raw = load_preset("dock-forward").to_dict()
    raw.pop("augment")
    return SpecBundle.from_dict(raw, "nomirror.toml")


def test_mirror_of_dataset_named_actions_missing_partner(tmp_path: Path) -> None:
    # the dataset knows only F and L: the mirror of L (R) is not representable
    src = forward_dataset(tmp_path / "raw", [ramp(2)], [[0, 1]], action_names=["F", "L"])
    with pytest.raises(SpecError, match=r"'R' \(mirror of dataset action 'L'\) is not an action"):
        augment_dataset(src, tmp_path / "aug", spec="dock-forward", mirror=True)


def test_mirror_continuous_actions_unsupported(tmp_path: Path) -> None:
    src = tmp_path / "raw"
    feats = {
        "observation.state": Feature("float32", (3,), ["d", "phi", "alpha"]),
        "action": Feature("float32", (1,), ["vx"]),
    }
    cols = {"observation.state": ramp(2).astype(np.float32), "action": np.array([[1.0], [-1.0]])}
    write_dataset(src, [(cols, "t")], fps=5, features=feats)
    raw = load_preset("dock-forward").to_dict()
    raw["actions"]["prototypes"] = {"F": [1.0], "B": [-1.0]}
    with pytest.raises(SpecError, match="mirroring continuous action commands is not supported"):
        augment_dataset(src, tmp_path / "aug", spec=SpecBundle.from_dict(raw), mirror=True)


# --- pixels: reused where unchanged, flipped streaming where mirrored -----------------
VIDEO = "observation.images.head"


def _video_source(tmp_path: Path) -> Path:
    raw = forward_dataset(tmp_path / "vraw", [ramp(5), ramp(4, 1)], tasks=["t0", "t1"], video=True)
    out = tmp_path / "vdisc"
    discretize_dataset(raw, out, "dock-forward", coverage=False)
    return out


def test_noise_copies_reuse_the_source_video_without_decoding(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from dockrl.datasets.lerobot.stats import ImageHistogram
    from tests.pipeline.stages.discretize_support import forbid_pixel_work

    src = _video_source(tmp_path)
    forbid_pixel_work(monkeypatch)
    out = tmp_path / "aug"
    augment_dataset(src, out, noise=1.0, copies=2)
    s_reader, o_reader = DatasetReader(src), DatasetReader(out)
    # per source episode: original, 2 noise copies; every one references the source segment
    spans = [e.videos[VIDEO] for e in o_reader.episodes]
    assert spans == [s_reader.episodes[e].videos[VIDEO] for e in (0, 0, 0, 1, 1, 1)]
    mp4 = src / s_reader.info.video_file(VIDEO, 0, 0)
    assert sorted((out / "videos").rglob("*.mp4")) == [out / s_reader.info.video_file(VIDEO, 0, 0)]
    assert (out / s_reader.info.video_file(VIDEO, 0, 0)).stat().st_ino == mp4.stat().st_ino
    monkeypatch.undo()
    # dataset pixel stats are exact over the output's frames (each source episode thrice;
    # pixels as the source's encoder got them, which its stored histograms count)
    from tests.pipeline.stages.discretize_support import image

    hist = ImageHistogram()
    for e, n in ((0, 5), (0, 5), (0, 5), (1, 4), (1, 4), (1, 4)):
        for k in range(n):
            hist.add(image(e, k))
    for name, value in hist.stats().items():
        np.testing.assert_allclose(o_reader.stats[VIDEO][name], value, err_msg=name)
    np.testing.assert_array_equal(
        o_reader.episode(4).frames[VIDEO], s_reader.episode(1).frames[VIDEO]
    )


def test_mirror_reencodes_flipped_frames_and_keeps_originals_linked(tmp_path: Path) -> None:
    src = _video_source(tmp_path)
    out = tmp_path / "aug"
    augment_dataset(src, out, mirror=True)
    s_reader, o_reader = DatasetReader(src), DatasetReader(out)
    assert o_reader.episodes[0].videos[VIDEO] == s_reader.episodes[0].videos[VIDEO]
    assert o_reader.episodes[1].videos[VIDEO]["file_index"] == 1  # the mirror: own file
    for out_ep, src_ep in ((1, 0), (3, 1)):
        got = o_reader.episode(out_ep).frames[VIDEO].astype(float)
        want = s_reader.episode(src_ep).frames[VIDEO][:, :, ::-1].astype(float)
        assert got.shape == want.shape and np.abs(got - want).mean() < 6.0
    np.testing.assert_array_equal(
        o_reader.episode(2).frames[VIDEO], s_reader.episode(1).frames[VIDEO]
    )

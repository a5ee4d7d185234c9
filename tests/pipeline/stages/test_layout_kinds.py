"""Issue 23: what LeRobot trains on. Every dataset kind dockrl writes has an action
vector with the label beside it, a finite state with absence as its own column, and
a ``meta/stats.json`` without NaN or Inf."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dockrl.datasets.lerobot.layout import ABSENT_FILL
from dockrl.datasets.lerobot.merge import merge_datasets
from dockrl.datasets.lerobot.reader import DatasetReader
from dockrl.datasets.spec.discretizer import load_preset
from dockrl.experiments.table1 import Table1Config, write_teleop_dataset
from dockrl.pipeline.stages.augment import augment_dataset
from dockrl.pipeline.stages.binding import bind_spec, states_of
from dockrl.pipeline.stages.discretize import discretize_dataset
from dockrl.pipeline.stages.ingest import IngestOptions, ingest
from tests.mcap_builders import docking_messages, topic_map_toml, write_ros2

NAN_AT = (1, 3)  # steps whose state is "marker not detected"
COMMANDS = """command_names = ["forward", "lateral", "turn"]
[action.commands]
F = [1.0, 0.0, 0.0]
B = [-1.0, 0.0, 0.0]
L = [0.0, 1.0, 0.0]
R = [0.0, -1.0, 0.0]
TL = [0.0, 0.0, 1.0]
TR = [0.0, 0.0, -1.0]
"""


def _state(k: int) -> tuple[float, float, float]:
    if k in NAN_AT:
        return (math.nan, math.nan, math.nan)
    return (40.0 - 3 * k, 0.5 * k - 2.0, 0.02 * k - 0.1)


def _ingested(tmp_path: Path, *, camera: bool, commands: bool = True, env: bool = True) -> Path:
    rec = tmp_path / "rec"
    rec.mkdir(exist_ok=True)
    for i, n in enumerate((6, 7)):
        msgs = docking_messages(
            n, start=10**18 + i * 10**12, state=_state, camera=(16, 24) if camera else None
        )
        write_ros2(rec / f"r{i}.mcap", msgs)
    text = topic_map_toml(camera=camera)
    text = text.replace("max_age = 0.5\n", "max_age = 0.5\nallow_nan = true\n", 1)
    if commands:
        text = text.replace(
            'names = ["F", "B", "L", "R", "TL", "TR"]\n',
            'names = ["F", "B", "L", "R", "TL", "TR"]\n' + COMMANDS,
            1,
        )
    if env:
        text = "environment_state = true\n" + text
    tmap = tmp_path / "map.toml"
    tmap.write_text(text)
    out = tmp_path / ("cam" if camera else "state-only")
    ingest([rec], tmap, out, IngestOptions(workers=0, image_mode=True))
    return out


def _finite_stats(root: Path) -> dict[str, Any]:
    stats = json.loads((root / "meta" / "stats.json").read_text())
    for key, per in stats.items():
        for name, value in per.items():
            arr = np.asarray(value, dtype=np.float64)
            assert np.isfinite(arr).all(), f"{root}: stats {key}.{name} = {value}"
    return stats


def test_ingest_writes_the_command_the_label_and_presence(tmp_path: Path) -> None:
    root = _ingested(tmp_path, camera=False)
    r = DatasetReader(root)
    feats = r.info.features
    assert (feats["action"].dtype, feats["action"].shape) == ("float32", (3,))
    assert feats["action"].names == ["forward", "lateral", "turn"]
    assert (feats["action_index"].dtype, feats["action_index"].names) == (
        "int64",
        ["F", "B", "L", "R", "TL", "TR"],
    )
    ep = r.episode(0)
    index = ep.frames["action_index"].ravel()
    assert index.tolist() == [0, 1, 2, 3, 4, 5]  # docking_messages cycles the labels
    want = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    np.testing.assert_array_equal(ep.frames["action"], want)
    state, present = ep.frames["observation.state"], ep.frames["observation.state_present"]
    assert np.isfinite(state).all()
    assert present[:, 0].tolist() == [0.0 if k in NAN_AT else 1.0 for k in range(6)]
    assert (state[list(NAN_AT)] == ABSENT_FILL).all()
    assert state[0].tolist() == pytest.approx([40.0, -2.0, -0.1])
    np.testing.assert_array_equal(ep.frames["observation.environment_state"], state)
    assert r.sidecar.layout == 3 and r.sidecar.action_commands is not None
    assert r.sidecar.action_commands["commands"]["TR"] == [0.0, 0.0, -1.0]
    _finite_stats(root)


def test_without_commands_the_action_is_one_hot_and_a_camera_means_no_env_state(
    tmp_path: Path,
) -> None:
    root = _ingested(tmp_path, camera=True, commands=False)
    r = DatasetReader(root)
    assert "observation.environment_state" not in r.info.features  # the camera is the input
    ep = r.episode(1)
    np.testing.assert_array_equal(ep.frames["action"], np.eye(6)[[0, 1, 2, 3, 4, 5, 0]])
    assert r.info.features["action"].names == ["F", "B", "L", "R", "TL", "TR"]
    _finite_stats(root)


def test_environment_state_is_off_unless_asked(tmp_path: Path) -> None:
    root = _ingested(tmp_path, camera=False, env=False)
    assert "observation.environment_state" not in DatasetReader(root).info.features


def test_the_preset_reads_absence_from_state_present(tmp_path: Path) -> None:
    root = _ingested(tmp_path, camera=False)
    bundle = load_preset("dock-forward")
    reader = DatasetReader(root)
    binding = bind_spec(bundle, reader)
    assert binding.action_feature == "action_index" and len(binding.flags) == 3
    states = states_of(reader.episode(0).frames, binding)
    assert np.isnan(states[list(NAN_AT)]).all() and np.isfinite(states[[0, 2, 4, 5]]).all()


def test_every_derived_kind_keeps_stats_finite_and_the_mirror_commands(tmp_path: Path) -> None:
    root = _ingested(tmp_path, camera=True)
    disc = discretize_dataset(root, tmp_path / "disc", "dock-forward", coverage=False).output
    aug = augment_dataset(disc, tmp_path / "aug", mirror=True, noise=1.0).output
    merged = merge_datasets([disc, aug], tmp_path / "merged").output
    grid = write_teleop_dataset(tmp_path / "grid", Table1Config())
    for path in (disc, aug, merged, grid):
        _finite_stats(path)
    g = DatasetReader(grid)
    assert g.info.features["action"].names == ["dx", "dy"]
    moves = {"UP": [0, 1], "DOWN": [0, -1], "LEFT": [-1, 0], "RIGHT": [1, 0]}
    ep = g.episode(0).frames
    labels = [g.info.features["action_index"].names[int(a)] for a in ep["action_index"].ravel()]
    np.testing.assert_array_equal(ep["action"], [moves[lab] for lab in labels])
    r = DatasetReader(aug)
    d = DatasetReader(disc)
    bins = d.episode(0).frames["observation.state_bins"]
    absent = load_preset("dock-forward").discretizer.absent_bin
    assert (bins[list(NAN_AT)] == np.array(absent)).all()  # absent cells, as NaN gave
    names = r.info.features["action_index"].names
    table = r.sidecar.action_commands["commands"]  # type: ignore[index]
    for i in range(r.num_episodes):
        ep = r.episode(i, decode_video=False, decode_images=False)
        labels = [names[int(a)] for a in ep.frames["action_index"].ravel()]
        np.testing.assert_array_equal(ep.frames["action"], [table[lab] for lab in labels])
        present = ep.frames["observation.state_present"]
        state = ep.frames["observation.state"]
        assert (state[present == 0.0] == ABSENT_FILL).all()  # noise leaves the fill alone
    mirrored = [i for i, p in r.sidecar.episodes.items() if p.transform == "mirror"]
    original = r.episode(0, decode_video=False, decode_images=False).frames["action_index"]
    mirror = r.episode(mirrored[0], decode_video=False, decode_images=False).frames["action_index"]
    swap = {"L": "R", "R": "L", "TL": "TR", "TR": "TL"}
    assert [names[int(a)] for a in mirror.ravel()] == [
        swap.get(names[int(a)], names[int(a)]) for a in original.ravel()
    ]


def test_refine_appends_to_a_dataset_written_before_in_its_layout(tmp_path: Path) -> None:
    """A layout-2 base (the sidecar-v1 fixture: index in `action`) gets layout-2 additions."""
    from dockrl.pipeline.refine.additions import add_demonstrations
    from dockrl.pipeline.refine.wiring import discretize_like, ingest_like
    from dockrl.pipeline.stages.teleop import TeleopOptions, record_demonstrations

    base = Path(__file__).resolve().parents[2] / "fixtures" / "sidecar-v1" / "merged"
    assert DatasetReader(base).sidecar.layout == 2
    rec = tmp_path / "rec"
    record_demonstrations(
        "dock-forward", rec, TeleopOptions(n_episodes=1, seed=4, max_steps=10, keep_failed=True)
    )
    raw = ingest_like(sorted(rec.glob("*.mcap")), base, tmp_path / "raw")
    r = DatasetReader(raw)
    assert r.info.features["action"].dtype == "int64" and "action_index" not in r.info.features
    assert r.sidecar.layout == 2 and r.sidecar.action_commands is None
    disc = discretize_like(raw, base, tmp_path / "disc")
    merged = DatasetReader(add_demonstrations(base, disc, tmp_path / "merged"))
    assert merged.num_episodes == DatasetReader(base).num_episodes + 1
    assert merged.sidecar.layout == 2

"""The train stage: discretized dataset -> policy directory + fields.png."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.lerobot.writer import DatasetWriter
from dockrl.errors import NotDiscretizedError, OutputExistsError, TrainingError
from dockrl.experiments.table1 import Table1Config, write_teleop_dataset
from dockrl.pipeline.stages.train import TrainConfig, load_training_data, train_policy
from dockrl.training.policy import Policy


@pytest.fixture(scope="module")
def grid_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("ds") / "grid"
    return write_teleop_dataset(root, Table1Config())


def test_load_training_data(grid_dataset: Path) -> None:
    data = load_training_data(grid_dataset)
    assert [len(d) for d in data.demos] == [24, 36, 36]
    assert data.shape == (25, 25) and data.action_names == ["UP", "DOWN", "LEFT", "RIGHT"]
    assert data.source["content_hash"].startswith("sha256:")
    assert data.demos[0].rewards[-1] == 1.0 and data.demos[0].rewards[:-1].sum() == 0.0


@pytest.mark.parametrize("algorithm", ["sarsa", "sarsa-lambda", "bc"])
def test_train_writes_policy_that_follows_demos(
    grid_dataset: Path, tmp_path: Path, algorithm: str
) -> None:
    cfg = TrainConfig(algorithm=algorithm, activation="single", trials=60)
    result = train_policy(grid_dataset, tmp_path / "pol", cfg)
    assert result.fields_png is not None and result.fields_png.stat().st_size > 1000
    pol = Policy.load(tmp_path / "pol")
    assert pol.algorithm == algorithm
    cfg_json = json.loads((tmp_path / "pol" / "config.json").read_text())
    assert (
        cfg_json["source"]["content_hash"]
        == load_training_data(grid_dataset).source["content_hash"]
    )
    assert cfg_json["training"]["trials"] == 60
    for demo in load_training_data(grid_dataset).demos:
        acts = [pol.act(b.astype(np.float64)) for b in demo.bins]
        assert acts == demo.actions.tolist()


def test_gaussian_policy_reaches_goal_greedily(grid_dataset: Path, tmp_path: Path) -> None:
    result = train_policy(grid_dataset, tmp_path / "g", TrainConfig(trials=300))
    pol = result.policy
    moves = {0: (0, 1), 1: (0, -1), 2: (-1, 0), 3: (1, 0)}
    for start, length in [((12, 0), 24), ((0, 0), 36), ((24, 0), 36)]:
        pos = start
        for _ in range(length):
            dx, dy = moves[pol.act(np.array(pos, dtype=np.float64))]
            pos = (min(24, max(0, pos[0] + dx)), min(24, max(0, pos[1] + dy)))
            if pos == (12, 24):
                break
        assert pos == (12, 24)


def test_exclude_augmented(tmp_path: Path, grid_dataset: Path) -> None:
    import shutil

    root = tmp_path / "aug"
    shutil.copytree(grid_dataset, root)
    meta_path = root / "meta" / "dockrl.json"
    meta = json.loads(meta_path.read_text())
    meta["episodes"] = {"1": {"augmented": True}, "2": {"augmented": True}}
    meta_path.write_text(json.dumps(meta))
    data = load_training_data(root, include_augmented=False)
    assert [d.episode_index for d in data.demos] == [0]


def test_errors(tmp_path: Path) -> None:
    from dockrl.datasets.lerobot.info import Feature

    root = tmp_path / "raw"
    with DatasetWriter(root, fps=1, features={"observation.state": Feature("float32", (2,))}) as w:
        w.add_frame({"observation.state": np.zeros(2, dtype=np.float32)}, task="t")
        w.save_episode()
        w.finalize()
    with pytest.raises(NotDiscretizedError, match=r"raw: meta/dockrl\.json: spec: missing"):
        load_training_data(root)
    with pytest.raises(TrainingError, match="algorithm: expected one of"):
        from dockrl.pipeline.stages.train import fit_policy

        fit_policy(load_training_data(_grid(tmp_path)), TrainConfig(algorithm="ppo"))


def _grid(tmp_path: Path) -> Path:
    return write_teleop_dataset(tmp_path / "g2", Table1Config(size=5, goal=(2, 4)))


def test_missing_column(tmp_path: Path) -> None:
    from dockrl.datasets.lerobot.info import Feature

    root = tmp_path / "nobins"
    with DatasetWriter(root, fps=1, features={"observation.state": Feature("float32", (2,))}) as w:
        var = {"name": "x", "range": [0, 1], "bins": 2}
        raw = {"variables": [var], "actions": {"names": ["a"]}}
        w.set_metadata("version", 2)
        w.set_metadata("spec", raw)
        w.add_frame({"observation.state": np.zeros(2, dtype=np.float32)}, task="t")
        w.save_episode()
        w.finalize()
    with pytest.raises(
        NotDiscretizedError, match=r"observation\.state_bins: column missing, dataset is not"
    ):
        load_training_data(root)


def test_three_variable_dataset_with_absent_values(tmp_path: Path) -> None:
    from dockrl.datasets.lerobot.info import Feature

    spec = {
        "variables": [
            {"name": "size", "range": [13.0, 40.0], "bins": 10, "absent": True},
            {"name": "size_r", "range": [13.0, 40.0], "bins": 10, "absent": True},
            {"name": "pan", "range": [-0.5, 0.5], "bins": 5},
        ]
    }
    feats = {
        "observation.state_bins": Feature("int64", (3,)),
        "action_index": Feature("int64", (1,)),
        "next.reward": Feature("float32", (1,)),
    }
    root = tmp_path / "dock"
    with DatasetWriter(root, fps=1, features=feats) as w:
        w.set_metadata("discretizer", spec)
        w.set_metadata("actions", ["F", "B", "L", "R", "TL", "TR"])
        for bins, a, r in [([10, 3, 2], 4, 0.0), ([5, 5, 2], 0, 0.0), ([8, 8, 2], 0, 1.0)]:
            w.add_frame(
                {"observation.state_bins": bins, "action_index": a, "next.reward": r}, task="t"
            )
        w.save_episode()
        w.finalize()
    result = train_policy(root, tmp_path / "pol", TrainConfig(trials=30))
    assert result.fields_png is not None and result.fields_png.exists()
    pol = result.policy
    assert pol.act(np.array([np.nan, 22.0, 0.0])) == 4  # left landmark lost: turn
    assert pol.act(np.array([35.0, 35.0, 0.0])) == 0
    # the absent bin is a state of its own: no F weight leaks into it from present states
    w_f = pol.weights[0].reshape(11, 11, 5)
    assert np.all(w_f[10] == 0.0) and np.all(w_f[:, 10] == 0.0)


def test_existing_policy_refused_unless_overwrite(grid_dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "pol"
    train_policy(grid_dataset, out, TrainConfig(activation="single", trials=2))
    before = (out / "config.json").read_text()
    with pytest.raises(OutputExistsError, match=r"pol: already exists \(pass overwrite=True"):
        train_policy(grid_dataset, out, TrainConfig(activation="single", trials=5))
    assert (out / "config.json").read_text() == before  # nothing replaced
    with pytest.raises(OutputExistsError, match="pol: already exists"):
        Policy.load(out).save(out)
    train_policy(grid_dataset, out, TrainConfig(activation="single", trials=5), overwrite=True)
    assert json.loads((out / "config.json").read_text())["training"]["trials"] == 5

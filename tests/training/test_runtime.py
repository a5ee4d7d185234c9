"""The policy runtime API (dockrl.training.runtime): load, act, unlearnt, errors, light imports."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dockrl.errors import PolicyError
from dockrl.training.activation import SingleActivation
from dockrl.training.demos import Demonstration
from dockrl.training.policy import Policy
from dockrl.training.runtime import load
from dockrl.training.sarsa import SupervisedSarsa

SPEC = {
    "variables": [
        {"name": "x", "feature": "observation.state", "range": [0, 4], "integer": True},
        {"name": "y", "feature": "observation.state", "range": [0, 4], "integer": True},
    ]
}
NAMES = ["UP", "DOWN", "LEFT", "RIGHT"]


def _policy_dir(tmp_path: Path) -> Path:
    # along y = 0 to the right, then up the x = 4 column to the goal (4, 4)
    demo = Demonstration(
        np.array([[0, 0], [1, 0], [2, 0], [3, 0], [4, 0], [4, 1], [4, 2], [4, 3]]),
        np.array([3, 3, 3, 3, 0, 0, 0, 0]),
        np.array([0.0] * 7 + [1.0]),
    )
    model = SupervisedSarsa(25, 4, SingleActivation((5, 5)))
    model.fit([demo], trials=20)
    return Policy(model, SPEC, NAMES).save(tmp_path / "policy")


def test_act_gives_labels_from_sequences_and_mappings(tmp_path: Path) -> None:
    pol = load(_policy_dir(tmp_path))
    assert pol.state_names == ("x", "y")
    assert pol.actions == tuple(NAMES)
    assert pol.act([1.0, 0.0]) == "RIGHT"
    assert pol.act(np.array([4.0, 2.0])) == "UP"
    assert pol.act({"y": 0.0, "x": 2.0}) == "RIGHT"
    q = pol.q_values([1.0, 0.0])
    assert max(q, key=q.__getitem__) == "RIGHT"
    assert not pol.unlearnt([1.0, 0.0])
    assert pol.unlearnt([0.0, 4.0])  # never demonstrated: all values equal


def test_wrong_states_are_one_line_errors(tmp_path: Path) -> None:
    pol = load(_policy_dir(tmp_path))
    with pytest.raises(PolicyError, match=r"policy: state: missing \['y'\]"):
        pol.act({"x": 1.0})
    with pytest.raises(PolicyError, match=r"state: 3 values for 2 \['x', 'y'\]"):
        pol.act([1.0, 2.0, 3.0])
    with pytest.raises(PolicyError, match=r"nowhere/config.json: .*\(not a policy directory"):
        load(tmp_path / "nowhere")


def test_runtime_imports_neither_simulator_nor_learning_frameworks(tmp_path: Path) -> None:
    policy = _policy_dir(tmp_path)
    code = (
        "import json, sys\n"
        "from dockrl.training.runtime import load\n"
        f"label = load({str(policy)!r}).act([2.0, 0.0])\n"
        "heavy = ['pybullet', 'torch', 'gymnasium', 'cv2', 'av', 'pyarrow', 'matplotlib']\n"
        "print(json.dumps({'label': label, 'loaded': [m for m in heavy if m in sys.modules]}))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert json.loads(out.strip().splitlines()[-1]) == {"label": "RIGHT", "loaded": []}

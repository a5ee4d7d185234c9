"""The one factory of the loop's stages: the shared data stages, the operator's own."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dockrl.datasets.lerobot.writer import write_dataset
from dockrl.errors import PipelineError
from dockrl.pipeline.refine.additions import add_demonstrations, summarize_dataset
from dockrl.pipeline.refine.failure_regions import Workspace
from dockrl.pipeline.refine.hub_store import HubStore
from dockrl.pipeline.refine.strategies import identity
from dockrl.pipeline.refine.wiring import (
    discretize_like,
    ingest_like,
    unlearnt_flags,
    wire_stages,
)
from tests.pipeline.refine.support import FEATS, small_dataset

WS = Workspace(("x",), (0.0,), (1.0,))


def _train(dataset: Path, out: Path, seed: int) -> Path:
    return out


def _evaluate(policy, n, seed, poses):  # pragma: no cover - never called here
    raise AssertionError


def test_the_data_stages_are_the_shared_ones_and_the_rest_the_operators():
    store = HubStore(hub=None, repo="lab/x")
    human = wire_stages(store, WS, train=_train, evaluate=_evaluate, pose_names=("x",))
    assert (human.ingest, human.discretize) == (ingest_like, discretize_like)
    assert (human.merge, human.summarize) == (add_demonstrations, summarize_dataset)
    assert human.commit == store.commit and human.workspace is WS
    assert human.train is _train and human.evaluate is _evaluate and human.collect is None
    assert human.to_pose is identity and human.pose_names == ("x",)
    assert not human.takeover_prefix

    def collect(requests, out, seed):  # pragma: no cover - never called here
        return []

    sim = wire_stages(store, WS, train=_train, evaluate=_evaluate, collect=collect,
                      to_pose=np.negative, takeover_prefix=True)  # fmt: skip
    assert sim.collect is collect and sim.to_pose is np.negative and sim.takeover_prefix


class _Q:
    """Equal action values where the state's first component is 0 (planted)."""

    def q_values(self, state):
        return np.array([2.0, 2.0]) if state[0] == 0 else np.array([2.0, 3.0])


def test_unlearnt_flags_mark_only_states_with_all_values_equal():
    states = np.array([[0.0, 1.0], [1.0, 1.0], [0.0, 5.0]])
    assert unlearnt_flags(_Q(), states) == (True, False, True)


def test_a_base_without_topic_map_or_spec_is_one_line(tmp_path):
    base = small_dataset(tmp_path / "base", [[[0, 0], [1, 1]]])  # a spec, no topic map
    with pytest.raises(PipelineError, match=r"base: meta/dockrl.json: topic_map: missing"):
        ingest_like([], base, tmp_path / "raw")
    cols = {"observation.state": np.zeros((2, 2), dtype=np.float32),
            "action": np.zeros((2, 1), dtype=np.int64)}  # fmt: skip
    feats = {k: FEATS[k] for k in cols}
    raw = write_dataset(tmp_path / "raw", [(cols, "dock")], fps=10, features=feats, metadata={})
    with pytest.raises(PipelineError, match=r"raw: meta/dockrl.json: spec: missing"):
        discretize_like(raw, raw, tmp_path / "disc")

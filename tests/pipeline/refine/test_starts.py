"""refine/starts: start poses by the scenario's start parameters."""

import numpy as np
import pytest

from dockrl.evaluation.envs.docking.scenario import BACKWARD, FORWARD
from dockrl.pipeline.refine.starts import (
    pose_to_start,
    poses_to_starts,
    start_to_pose,
    start_workspace,
)


@pytest.mark.parametrize("scenario", [FORWARD, BACKWARD])
def test_start_parameters_roundtrip_and_workspace_covers_random_starts(scenario):
    ws = start_workspace(scenario)
    rng = np.random.default_rng(0)
    poses = np.array([scenario.sample_start(rng) for _ in range(50)])
    starts = poses_to_starts(scenario, poses)
    assert (starts >= np.array(ws.low) - 1e-9).all() and (starts <= np.array(ws.high) + 1e-9).all()
    back = np.array([start_to_pose(scenario, s) for s in starts])
    assert np.allclose(back[:, :2], poses[:, :2])
    assert np.allclose(np.cos(back[:, 2] - poses[:, 2]), 1.0)
    assert pose_to_start(scenario, back[0]) == pytest.approx(tuple(starts[0]))

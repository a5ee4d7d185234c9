"""Tests of dockrl.evaluation.envs.docking.perceived: the perceived pose of Fig. 8."""

from __future__ import annotations

import math

import pytest

from dockrl.evaluation.envs.docking.perceived import backward_perceived_pose, forward_perceived_pose


def test_perceived_pose_inverts_the_noise_free_perception() -> None:
    from dockrl.evaluation.envs.docking.envs import DockBackwardEnv, DockForwardEnv

    cases = [
        (DockForwardEnv, forward_perceived_pose, [(0.40, 0.0, math.pi), (0.30, 0.03, 3.0)]),
        (DockBackwardEnv, backward_perceived_pose, [(0.35, 0.05, math.pi / 2), (0.25, 0.0, 1.5)]),
    ]
    for cls, fn, poses in cases:
        env = cls(noise=False, perception_noise=False)
        for pose in poses:
            obs, _info = env.reset(seed=0, options={"pose": pose})
            got = fn(obs.tolist())
            assert got[0] == pytest.approx(pose[0], abs=0.01)
            assert got[1] == pytest.approx(pose[1], abs=0.025)
            dyaw = (got[2] - pose[2] + math.pi) % (2 * math.pi) - math.pi
            assert abs(dyaw) < math.radians(6.0)


def test_perceived_pose_absent_marker_is_none() -> None:
    assert backward_perceived_pose([math.nan, 20.0, 1.5]) == [None, None, None]
    assert backward_perceived_pose([None, 20.0, 1.5]) == [None, None, None]

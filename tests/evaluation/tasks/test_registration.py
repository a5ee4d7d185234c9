"""Tests of dockrl.evaluation.tasks.registration: gymnasium registration of the envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import dockrl.evaluation.tasks.registration as envs


def test_registered_ids_and_entry_points() -> None:
    for env_id, entry in envs.ENVS.items():
        assert gym.registry[env_id].entry_point == entry
    assert set(envs.ENVS) == {
        "dockrl/GridWorld-v0",
        "dockrl/DockForward-v0",
        "dockrl/DockBackward-v0",
    }


def test_registration_is_idempotent() -> None:
    before = {k: gym.registry[k] for k in envs.ENVS}
    assert envs.register_envs() == []
    assert {k: gym.registry[k] for k in envs.ENVS} == before


def test_make_docking_envs_with_kwargs() -> None:
    for env_id in ("dockrl/DockForward-v0", "dockrl/DockBackward-v0"):
        env = gym.make(env_id, max_steps=3)
        obs, info = env.reset(seed=0)
        assert obs.shape == (3,) and obs.dtype == np.float32 and "true_pose" in info
        for _ in range(3):
            *_, terminated, truncated, info = env.step(2)
            if terminated or truncated:
                break
        assert "outcome" in info
        env.close()


def test_make_gridworld_resolves_its_entry_point() -> None:
    env = gym.make("dockrl/GridWorld-v0")
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.close()

"""Tests of dockrl.evaluation.envs.docking.world: the pybullet scene and head-camera images."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.scenario import MARKERS
from dockrl.evaluation.envs.docking.world import DockWorld

WHITE_MIN = 200  # the markers' quiet zone renders bright


def test_render_shape_and_marker_position() -> None:
    cam = CameraModel(160, 120)
    with DockWorld(cam) as world:
        pose = (0.40, 0.0, math.pi)
        img = world.render(pose)
        assert img.shape == (120, 160, 3) and img.dtype == np.uint8
        # the big marker's centre projects where its black code area is drawn
        big = next(m for m in MARKERS if m.marker_id == 0)
        u, v = cam.project(big.corners(), pose).mean(axis=0)
        patch = img[int(v) - 8 : int(v) + 8, int(u) - 8 : int(u) + 8]
        assert patch.min() < 40  # black code cells
        assert img[2:10, 2:10].min() >= WHITE_MIN  # background above the plate, nothing drawn


def test_turning_away_shows_no_markers() -> None:
    with DockWorld(CameraModel(160, 120)) as world:
        away = world.render((0.40, 0.0, 0.0))
        assert away.min() > 100  # nothing dark in view


def test_head_pan_turns_the_view() -> None:
    with DockWorld(CameraModel(160, 120)) as world:
        # body facing +y, head turned 90° left looks at the panel like facing -x
        a = world.render((0.40, 0.0, math.pi))
        b = world.render((0.40, 0.0, math.pi / 2), pan=math.pi / 2)
        assert np.abs(a.astype(int) - b.astype(int)).mean() < 1.0


def test_full_scene_draws_the_floor() -> None:
    with DockWorld(CameraModel(160, 120), scene="full") as world:
        img = world.render((0.40, 0.0, math.pi))
        assert img[-10:].max() < 200  # the floor fills the bottom rows


def test_bad_scene_and_closed_world_raise() -> None:
    with pytest.raises(EvaluationError, match="scene: unknown scene 'fancy'"):
        DockWorld(CameraModel(160, 120), scene="fancy")
    world = DockWorld(CameraModel(160, 120))
    world.close()
    world.close()  # idempotent
    with pytest.raises(EvaluationError, match="render: the world is closed"):
        world.render((0.4, 0.0, math.pi))

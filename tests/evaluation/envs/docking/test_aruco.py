"""Tests of dockrl.evaluation.envs.docking.aruco: marker detection and rendered perception."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from dockrl.errors import PerceptionError
from dockrl.evaluation.envs.docking.aruco import MarkerDetector, RenderedPerception
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.markers import texture_image
from dockrl.evaluation.envs.docking.perception import drop_oblique


def test_detects_a_synthetic_marker_with_ordered_corners() -> None:
    canvas = np.full((200, 200, 3), 255, np.uint8)
    tex = texture_image(2, 60)  # 90x90 with border 15
    canvas[50:140, 30:120] = tex
    det = MarkerDetector().detect(canvas)
    assert list(det) == [2]
    np.testing.assert_allclose(det[2][0], [45, 65], atol=1.0)  # top-left first
    np.testing.assert_allclose(det[2][2], [104, 124], atol=1.0)


def test_empty_image_gives_no_detections() -> None:
    assert MarkerDetector().detect(np.full((60, 80), 128, np.uint8)) == {}


def test_bad_images_raise() -> None:
    with pytest.raises(PerceptionError, match="image: need uint8"):
        MarkerDetector().detect(np.zeros((10, 10, 3), np.float32))
    with pytest.raises(PerceptionError, match="image: need uint8"):
        MarkerDetector().detect(np.zeros((10, 10, 4), np.uint8))


def test_rendered_perception_sees_the_station() -> None:
    cam = CameraModel(320, 240)
    perception = RenderedPerception(cam)
    try:
        det = perception.detect((0.40, 0.0, math.pi), 0.0, None)
        assert sorted(det) == [0, 1, 2]
        # the left marker (id 1) is on the image's left
        assert det[1][:, 0].mean() < cam.cx < det[2][:, 0].mean()
        assert perception.last_image is not None and perception.last_image.shape == (240, 320, 3)
        grey = cv2.cvtColor(perception.last_image, cv2.COLOR_RGB2GRAY)
        assert grey.min() < 50 and grey.max() > 200
        assert perception.detect((0.40, 0.0, 0.0), 0.0, None) == {}
    finally:
        perception.close()


def test_rendered_perception_skips_only_frames_without_a_marker() -> None:
    """A frame is skipped only when no marker could be in it: rendering it anyway
    detects nothing; a repeated (pose, pan) reuses the detections."""
    perc = RenderedPerception(CameraModel())
    try:
        rng = np.random.default_rng(0)
        skipped = 0
        for _ in range(60):
            pose = (float(rng.uniform(0.1, 0.6)), float(rng.uniform(-0.3, 0.3)), 0.0)
            pose = (pose[0], pose[1], math.pi + float(rng.uniform(-1.2, 1.2)))
            if perc.could_see(pose, 0.0):
                continue
            skipped += 1
            raw = perc.detector.detect(perc.world.render(pose, 0.0))
            assert drop_oblique(raw, pose, perc.camera, perc.max_view_deg) == {}
            assert perc.detect(pose, 0.0, None) == {}
            assert perc.last_image is None
        assert skipped > 5
        pose = (0.40, 0.0, math.pi)
        frames = perc.frames
        first = perc.detect(pose, 0.0, None)
        again = perc.detect(pose, 0.0, None)
        assert perc.frames == frames + 1 and sorted(first) == sorted(again) == [0, 1, 2]
        assert all(np.array_equal(first[k], again[k]) for k in first)
    finally:
        perc.close()

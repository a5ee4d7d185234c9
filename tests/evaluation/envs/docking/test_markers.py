"""Tests of dockrl.evaluation.envs.docking.markers: ArUco images and texture files."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.markers import (
    BORDER_FRACTION,
    dictionary,
    floor_texture_file,
    marker_image,
    texture_file,
    texture_image,
)


@pytest.mark.parametrize("marker_id", [0, 1, 2])
def test_texture_is_detectable_with_its_id(marker_id: int) -> None:
    tex = texture_image(marker_id, 60)
    assert tex.shape == (90, 90, 3)
    border = round(60 * BORDER_FRACTION)
    assert (tex[:border] == 255).all() and (tex[:, -border:] == 255).all()
    detector = cv2.aruco.ArucoDetector(dictionary(), cv2.aruco.DetectorParameters())
    corners, ids, _ = detector.detectMarkers(cv2.cvtColor(tex, cv2.COLOR_RGB2GRAY))
    assert ids is not None and ids.ravel().tolist() == [marker_id]
    # top-left corner first (an un-rotated, un-mirrored texture)
    assert corners[0].reshape(4, 2)[0] == pytest.approx([border, border], abs=1.0)


def test_marker_images_differ() -> None:
    assert not np.array_equal(marker_image(1, 48), marker_image(2, 48))


def test_texture_files_are_written_once_and_readable() -> None:
    path = texture_file(1)
    assert path == texture_file(1)
    img = cv2.imread(str(path))
    assert img is not None and img.shape == (144, 144, 3)
    floor = cv2.imread(str(floor_texture_file()), cv2.IMREAD_GRAYSCALE)
    assert floor is not None and set(np.unique(floor).tolist()) == {110, 150}


@pytest.mark.parametrize(
    ("args", "match"), [((50, 96), "marker_id: must be in"), ((1, 4), "side_px")]
)
def test_bad_marker_args_raise(args: tuple[int, int], match: str) -> None:
    with pytest.raises(EvaluationError, match=match):
        marker_image(*args)

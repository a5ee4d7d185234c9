"""ArUco marker images and the texture files the pybullet world puts on the station.

Markers come from OpenCV's ``DICT_4X4_50``. A marker texture gets a white
quiet-zone border (needed by the detector) and is mirrored horizontally:
pybullet's texture coordinates flip u on our quads, so the mirrored texture
renders the marker the right way round (checked by a detection test).

>>> img = marker_image(1, 60)
>>> img.shape, img.dtype.name, sorted(set(img.ravel().tolist()))
((60, 60), 'uint8', [0, 255])
"""

from __future__ import annotations

import tempfile
from functools import cache
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.scenario import QUIET_ZONE_FRACTION

#: The ArUco dictionary of the station's markers.
DICTIONARY = cv2.aruco.DICT_4X4_50
#: White border around the marker on its quad, as a fraction of the marker side.
BORDER_FRACTION = QUIET_ZONE_FRACTION


def dictionary() -> cv2.aruco.Dictionary:
    """The station's ArUco dictionary."""
    return cv2.aruco.getPredefinedDictionary(DICTIONARY)


def marker_image(marker_id: int, side_px: int = 96) -> NDArray[np.uint8]:
    """Grey (side, side) image of marker ``marker_id`` (black/white, no border)."""
    if not 0 <= marker_id < 50:
        msg = f"marker_id: must be in [0, 50) for DICT_4X4_50, got {marker_id}"
        raise EvaluationError(msg)
    if side_px < 6:
        msg = f"side_px: must be >= 6, got {side_px}"
        raise EvaluationError(msg)
    img = cv2.aruco.generateImageMarker(dictionary(), marker_id, side_px)
    return np.asarray(img, dtype=np.uint8)


def texture_image(marker_id: int, side_px: int = 96) -> NDArray[np.uint8]:
    """RGB texture: the marker with its white border, mirrored horizontally."""
    border = round(side_px * BORDER_FRACTION)
    img = cv2.copyMakeBorder(
        marker_image(marker_id, side_px),
        border,
        border,
        border,
        border,
        cv2.BORDER_CONSTANT,
        value=255,
    )
    rgb = np.repeat(img[:, :, None], 3, axis=2)
    return np.ascontiguousarray(rgb)


@cache
def texture_dir() -> Path:
    """A per-process temporary directory holding the texture PNGs."""
    return Path(tempfile.mkdtemp(prefix="dockrl-textures-"))


@cache
def texture_file(marker_id: int, side_px: int = 96) -> Path:
    """PNG file of :func:`texture_image` (written once per process)."""
    path = texture_dir() / f"aruco4x4_{marker_id}_{side_px}.png"
    if not cv2.imwrite(
        str(path), cv2.cvtColor(texture_image(marker_id, side_px), cv2.COLOR_RGB2BGR)
    ):
        msg = f"{path}: could not write the marker texture"  # pragma: no cover - disk full
        raise EvaluationError(msg)
    return path


@cache
def floor_texture_file(side_px: int = 256) -> Path:
    """A grey checker-board PNG for the floor (gives the images some texture)."""
    cells = 8
    yy, xx = np.mgrid[0:side_px, 0:side_px] * cells // side_px
    img = np.where((xx + yy) % 2 == 0, 150, 110).astype(np.uint8)
    path = texture_dir() / f"floor_{side_px}.png"
    cv2.imwrite(str(path), img)
    return path

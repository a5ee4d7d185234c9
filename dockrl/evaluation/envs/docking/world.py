"""The pybullet scene (DIRECT mode, headless): floor, docking station, ArUco quads, head camera.

The robot itself is not drawn (the camera is in its head); its pose comes
from :mod:`dockrl.evaluation.envs.docking.robot`. Images are rendered with
``ER_TINY_RENDERER`` (no GPU needed), ``shadow=0`` and no segmentation
mask. The tiny renderer's cost grows with the screen area of the geometry,
so the default ``scene="plate"`` draws only the three markers on a small
backing plate (~80 frames/s at 320x240); ``scene="full"`` adds the whole
panel, the charging block and a checker-board floor (~3x slower) for
pictures.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dockrl.errors import EvaluationError
from dockrl.evaluation.envs.docking.camera import CameraModel
from dockrl.evaluation.envs.docking.markers import BORDER_FRACTION, floor_texture_file, texture_file
from dockrl.evaluation.envs.docking.robot import Pose
from dockrl.evaluation.envs.docking.scenario import (
    CHARGER,
    MARKER_FACE_OFFSET_M,
    MARKERS,
    PANEL,
    Box2D,
    Marker,
)

#: Texture u/v of the quad corners (TL, TR, BR, BL as seen from the front).
#: The tiny renderer samples textures with v flipped; with these uvs the
#: plain marker image renders the right way round (a detection test checks it).
QUAD_UVS = [[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]]
PANEL_HEIGHT = 0.55
CHARGER_HEIGHT = 0.06
#: Lighting of the tiny renderer (bright, mostly ambient: high marker contrast).
LIGHT: dict[str, Any] = {
    "lightDirection": [1.0, 0.3, 2.0],
    "lightAmbientCoeff": 0.75,
    "lightDiffuseCoeff": 0.35,
    "lightSpecularCoeff": 0.0,
}


def _plate(world: DockWorld) -> None:
    """A backing plate just behind the markers."""
    ys = [m.y + s * m.size for m in world.markers for s in (-1.0, 1.0)]
    zs = [m.z + s * m.size for m in world.markers for s in (-1.0, 1.0)]
    y0, y1, z0, z1 = min(ys), max(ys), min(zs), max(zs)
    world._quad(
        [[0.0, y0, z1], [0.0, y1, z1], [0.0, y1, z0], [0.0, y0, z0]],
        [1.0, 0.0, 0.0],
        None,
        [0.55, 0.45, 0.35, 1.0],
    )


def _full(world: DockWorld) -> None:
    """Floor (2 m checker-board quad at z = 0), the station panel and the charging block."""
    s = 1.0
    world._quad(
        [[-s, s, 0.0], [s, s, 0.0], [s, -s, 0.0], [-s, -s, 0.0]],
        [0.0, 0.0, 1.0],
        str(floor_texture_file()),
        [1.0, 1.0, 1.0, 1.0],
    )
    world._box(PANEL, 0.0, PANEL_HEIGHT, [0.55, 0.45, 0.35, 1.0])
    world._box(CHARGER, 0.0, CHARGER_HEIGHT, [0.25, 0.25, 0.3, 1.0])


#: scene name -> builder of everything but the markers
SCENES: dict[str, Any] = {"plate": _plate, "full": _full}


class DockWorld:
    """A pybullet DIRECT client holding the docking scene; ``render(pose, pan)`` -> RGB.

    Use as a context manager or call :meth:`close`.
    """

    def __init__(
        self, camera: CameraModel, markers: tuple[Marker, ...] = MARKERS, scene: str = "plate"
    ) -> None:
        from dockrl.evaluation.envs.docking.pybullet_quiet import import_pybullet

        pb = import_pybullet()
        if scene not in SCENES:
            msg = f"scene: unknown scene {scene!r} (known: {sorted(SCENES)})"
            raise EvaluationError(msg)
        self.scene = scene
        self._pb = pb
        self.camera = camera
        self.markers = markers
        self.client: int = pb.connect(pb.DIRECT)
        if self.client < 0:  # pragma: no cover - pybullet failure
            msg = "pybullet: connect(DIRECT) failed"
            raise EvaluationError(msg)
        self._proj = pb.computeProjectionMatrixFOV(
            camera.vfov_deg, camera.width / camera.height, camera.near, camera.far
        )
        self._build()

    # --- scene -------------------------------------------------------------
    def _quad(
        self, verts: list[list[float]], normal: list[float], texture: str | None, rgba: list[float]
    ) -> int:
        pb, cid = self._pb, self.client
        shape = pb.createVisualShape(
            pb.GEOM_MESH,
            vertices=verts,
            indices=[0, 2, 1, 0, 3, 2],
            uvs=QUAD_UVS,
            normals=[normal] * 4,
            physicsClientId=cid,
        )
        body: int = pb.createMultiBody(baseMass=0, baseVisualShapeIndex=shape, physicsClientId=cid)
        if texture is not None:
            tex = pb.loadTexture(texture, physicsClientId=cid)
            pb.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=rgba, physicsClientId=cid)
        else:
            pb.changeVisualShape(body, -1, rgbaColor=rgba, physicsClientId=cid)
        return body

    def _box(self, box: Box2D, z0: float, z1: float, rgba: list[float]) -> int:
        pb, cid = self._pb, self.client
        half = [(box.x1 - box.x0) / 2, (box.y1 - box.y0) / 2, (z1 - z0) / 2]
        shape = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=cid
        )
        centre = [(box.x0 + box.x1) / 2, (box.y0 + box.y1) / 2, (z0 + z1) / 2]
        body: int = pb.createMultiBody(
            baseMass=0, baseVisualShapeIndex=shape, basePosition=centre, physicsClientId=cid
        )
        return body

    def _build(self) -> None:
        SCENES[self.scene](self)
        for m in self.markers:
            h = m.size / 2 * (1 + 2 * BORDER_FRACTION)
            x = MARKER_FACE_OFFSET_M  # just in front of the panel face
            verts = [
                [x, m.y - h, m.z + h],
                [x, m.y + h, m.z + h],
                [x, m.y + h, m.z - h],
                [x, m.y - h, m.z - h],
            ]
            self._quad(verts, [1.0, 0.0, 0.0], str(texture_file(m.marker_id)), [1, 1, 1, 1])

    # --- camera ------------------------------------------------------------
    def view_matrix(self, pose: Pose, pan: float = 0.0) -> Any:
        """pybullet view matrix of the head camera."""
        eye = self.camera.eye(pose)
        heading = pose[2] + pan
        target = eye + np.array([math.cos(heading), math.sin(heading), 0.0])
        return self._pb.computeViewMatrix(eye.tolist(), target.tolist(), [0.0, 0.0, 1.0])

    def render(self, pose: Pose, pan: float = 0.0) -> NDArray[np.uint8]:
        """RGB image (H, W, 3) uint8 seen from ``pose`` with the head at ``pan``."""
        pb, cam = self._pb, self.camera
        if self.client < 0:
            msg = "DockWorld: render: the world is closed"
            raise EvaluationError(msg)
        _, _, rgba, _, _ = pb.getCameraImage(
            cam.width,
            cam.height,
            self.view_matrix(pose, pan),
            self._proj,
            renderer=pb.ER_TINY_RENDERER,
            shadow=0,
            flags=pb.ER_NO_SEGMENTATION_MASK,
            physicsClientId=self.client,
            **LIGHT,
        )
        img = np.reshape(np.asarray(rgba, dtype=np.uint8), (cam.height, cam.width, 4))
        return np.ascontiguousarray(img[:, :, :3])

    def close(self) -> None:
        """Disconnect the pybullet client (idempotent)."""
        if self.client >= 0:
            self._pb.disconnect(physicsClientId=self.client)
            self.client = -1

    def __enter__(self) -> DockWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

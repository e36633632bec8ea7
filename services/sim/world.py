"""What the robots in one simulated home share, built once per scene (DESIGN.md section 5).

A :class:`SimWorld` holds the scene, its ray caster, the camera backend (``config.renderer``), the lidar
and the ground truth. A :class:`~sage.services.sim.core.SimCore` works in one; the robots of a fleet
(:mod:`.fleet`) share one, and see each other through their :class:`Neighbours`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sage.common.scene import MeshData, Scene
from sage.services.sim.config import SimConfig
from sage.services.sim.ground_truth import GroundTruth
from sage.services.sim.lidar import Lidar2D
from sage.services.sim.raycast import SceneRaycaster
from sage.services.sim.render import CameraRenderer, RenderedImages, RgbdRenderer

Pose2D = tuple[float, float, float]


def camera_renderer(raycaster: SceneRaycaster, config: SimConfig) -> CameraRenderer:
    """The camera backend ``config.renderer`` names (the rasteriser's OpenGL is loaded only if chosen)."""
    if config.renderer == "raster":
        from sage.services.sim.raster import RasterRenderer

        return RasterRenderer(raycaster, config.camera, threads=config.raycast_threads)
    return RgbdRenderer(raycaster, config.camera)


@dataclass(frozen=True)
class SimWorld:
    """The scene and what senses and judges it: ray caster, camera, lidar, ground truth."""

    scene: Scene
    meshes: Mapping[str, MeshData] | None
    raycaster: SceneRaycaster
    renderer: CameraRenderer
    lidar: Lidar2D
    ground_truth: GroundTruth
    categories: dict[int, str]

    @classmethod
    def build(
        cls,
        scene: Scene,
        config: SimConfig,
        meshes: Mapping[str, MeshData] | None,
        ground_truth: GroundTruth | None = None,
    ) -> SimWorld:
        raycaster = SceneRaycaster(scene, meshes, threads=config.raycast_threads)
        return cls(
            scene=scene,
            meshes=meshes,
            raycaster=raycaster,
            renderer=camera_renderer(raycaster, config),
            lidar=Lidar2D(raycaster, config.lidar),
            ground_truth=ground_truth or GroundTruth(scene, config.ground_truth, config.base, meshes),
            categories={o.id: o.category for o in scene.objects},
        )

    def changed(self, scene: Scene, config: SimConfig, bases_xy: Sequence[tuple[float, float]]) -> SimWorld:
        """This world with ``scene``'s objects (:mod:`.home_changes`), for bases standing at ``bases_xy``.

        Raises ValueError if rooms, walls or doors differ or an object would stand on a base.
        """
        if not isinstance(scene, Scene):
            raise ValueError("change_scene needs a Scene")
        if (scene.rooms, scene.walls, scene.doors) != (self.scene.rooms, self.scene.walls, self.scene.doors):
            raise ValueError("a changed scene keeps the rooms, walls and doors; only objects change")
        ground_truth = GroundTruth(scene, config.ground_truth, config.base, self.meshes)
        for x, y in bases_xy:
            if ground_truth.collides(x, y) and not self.ground_truth.collides(x, y):
                raise ValueError(f"the changed scene puts an object on the robot at ({x:.2f}, {y:.2f})")
        return SimWorld.build(scene, config, self.meshes, ground_truth)


class Neighbours(Protocol):
    """The other robots of a fleet as obstacles to one robot (:class:`~sage.services.sim.fleet.OtherBases`)."""

    def contact_point(self, x: float, y: float) -> tuple[float, float] | None:
        """Where a base centred at ``(x, y)`` would touch another robot's (None: it would not)."""
        ...

    def scan(self, pose: Pose2D, angles: np.ndarray, ranges: np.ndarray) -> np.ndarray:
        """``ranges`` of a scan from ``pose`` with the other robots in it."""
        ...

    def overlay(self, images: RenderedImages, T_map_cam: np.ndarray) -> RenderedImages:
        """``images`` seen from ``T_map_cam`` with the other robots in them."""
        ...

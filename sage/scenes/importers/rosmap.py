"""ROS ``map_server`` floor plans to scenes: occupied cells extruded to walls, objects as boxes.

The YAML (``image``, ``resolution``, ``origin [x, y, yaw]``, ``negate``, ``occupied_thresh``,
``free_thresh``, ``mode``) is read as map_server reads it: a pixel's value is the mean of its colour
channels, ``p = (255 - value) / 255`` (``value / 255`` with ``negate``), occupied above
``occupied_thresh``, free below ``free_thresh``, unknown in between in ``trinary`` mode (and for
fully transparent pixels), free in ``scale`` mode (map_server gives them costs, not walls); ``raw``
mode takes values as occupancy percentages (over 100: unknown). Image row 0 is the top of the map (largest y); the
lower-left pixel sits at ``origin`` and the map is turned by its yaw about it.

Occupied cells (and unknown ones, unless ``unknown_cells`` is ``free``: a SLAM map is unknown outside
the building, and the robot must not drive there) become wall boxes of ``wall_height_m``, runs of
cells merged to keep the mesh small (:func:`~.slicing.merge_cells`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from sage.common.geometry.grid import FREE, OCCUPIED, UNKNOWN
from sage.common.scene import Room, Scene, SceneObject
from sage.scenes.importers.assemble import AssembledScene, ObjectRecord
from sage.scenes.importers.config import ImportConfig
from sage.scenes.importers.slicing import merge_cells, rectangle_walls


class MapMetadata(BaseModel):
    """A map_server YAML file."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

    image: str = Field(min_length=1)
    resolution: float = Field(gt=0.0, le=10.0, description="metres per pixel")
    origin: tuple[float, float, float] = Field(description="x, y (m) of the lower-left pixel and yaw (rad)")
    negate: Literal[0, 1] = 0
    occupied_thresh: float = Field(default=0.65, gt=0.0, le=1.0)
    free_thresh: float = Field(default=0.196, ge=0.0, lt=1.0)
    mode: Literal["trinary", "scale", "raw"] = "trinary"

    @model_validator(mode="after")
    def _thresholds(self) -> MapMetadata:
        if self.free_thresh >= self.occupied_thresh:
            raise ValueError(
                f"free_thresh ({self.free_thresh}) must lie below occupied_thresh ({self.occupied_thresh})"
            )
        return self


def map_occupancy(value: np.ndarray, alpha: np.ndarray | None, meta: MapMetadata) -> np.ndarray:
    """int8 occupancy (100, 0, -1) in grid order (row 0 at the bottom) from a map image.

    ``value`` is the image's mean colour per pixel (H x W uint8, row 0 at the top); ``alpha`` its
    alpha channel if it has one.
    """
    if value.ndim != 2 or value.dtype != np.uint8 or value.size == 0:
        raise ValueError(
            f"the map image must be a non-empty H x W uint8 array, got {value.dtype} {value.shape}"
        )
    if alpha is not None and (alpha.shape != value.shape or alpha.dtype != np.uint8):
        raise ValueError(
            f"the alpha channel must match the image: {value.shape} uint8, got {alpha.dtype} {alpha.shape}"
        )
    v = value.astype(np.float64)
    if meta.mode == "raw":
        p, occupied, free, middle = v, meta.occupied_thresh * 100.0, meta.free_thresh * 100.0, UNKNOWN
    else:
        p = v / 255.0 if meta.negate else (255.0 - v) / 255.0
        occupied, free = meta.occupied_thresh, meta.free_thresh
        middle = UNKNOWN if meta.mode == "trinary" else FREE
    occupancy = np.where(p > occupied, OCCUPIED, np.where(p < free, FREE, middle))
    if meta.mode == "raw":
        occupancy = np.where(v > 100, UNKNOWN, occupancy)
    if alpha is not None:
        occupancy = np.where(alpha == 0, UNKNOWN, occupancy)
    return np.flipud(occupancy).astype(np.int8)


def map_scene(
    occupancy: np.ndarray,
    meta: MapMetadata,
    config: ImportConfig,
    name: str,
    objects: Sequence[tuple[SceneObject, ObjectRecord]] = (),
    rooms: Sequence[Room] = (),
) -> AssembledScene:
    """The scene of a floor plan (see the module docstring) with the given objects and rooms."""
    if occupancy.ndim != 2 or occupancy.dtype != np.int8:
        raise ValueError(f"occupancy must be an H x W int8 grid, got {occupancy.dtype} {occupancy.shape}")
    solid = occupancy == OCCUPIED
    if config.unknown_cells == "occupied":
        solid |= occupancy == UNKNOWN
    res = meta.resolution
    ox, oy, yaw = meta.origin
    max_cells = max(1, math.floor(config.max_wall_thickness_m / res + 1e-9))
    walls = rectangle_walls(merge_cells(solid, max_cells), (ox, oy), res, config.wall_height_m, yaw)
    if not rooms:
        h, w = occupancy.shape
        c, s = math.cos(yaw), math.sin(yaw)
        corners = [(0.0, 0.0), (w * res, 0.0), (w * res, h * res), (0.0, h * res)]
        polygon = [(ox + c * x - s * y, oy + s * x + c * y) for x, y in corners]
        rooms = [Room(id=1, room_type=config.default_room_type, polygon_xy=polygon)]
    scene = Scene(
        name=name[:128] or "imported map",
        kind="custom",
        wall_height_m=config.wall_height_m,
        ceiling=True,
        rooms=list(rooms),
        walls=walls,
        objects=[o for o, _ in objects],
    )
    return AssembledScene(scene, {}, [r for _, r in objects])

"""ROS ``map_server`` floor plans to scenes: occupied cells extruded to walls, objects as boxes.

The YAML (``image``, ``resolution``, ``origin [x, y, yaw]``, ``negate``, ``occupied_thresh``,
``free_thresh``, ``mode``) is read as map_server reads it: a pixel's value is the mean of its colour
channels, ``p = (255 - value) / 255`` (``value / 255`` with ``negate``), occupied above
``occupied_thresh``, free below ``free_thresh``, unknown in between in ``trinary`` mode (and for
fully transparent pixels), free in ``scale`` mode (map_server gives them costs, not walls); ``raw``
mode takes values as occupancy percentages (over 100: unknown). Image row 0 is the top of the map (largest y); the
lower-left pixel sits at ``origin`` and the map is turned by its yaw about it.

Occupied cells become wall boxes of ``wall_height_m``, runs of cells merged to keep the mesh small
(:func:`~.slicing.merge_cells`). Unknown cells become what ``unknown_cells`` says: ``solid`` (walls:
a SLAM map is unknown outside the building, and the robot must not drive there), ``free`` (floor), or
``unknown`` (neither: the single room is then made of the free cells' rectangles, so the robot never
drives onto unknown cells, and the camera and lidar find nothing there).

Thresholds are faithful to map_server, which can surprise: map_saver writes unknown cells as the
grey 205 (``p = 0.196``), and a YAML whose ``free_thresh`` is above that (or, with ``negate``, whose
``occupied_thresh`` is below it) reads every unknown cell as free (occupied).
:func:`unknown_grey_warning` says so, with the area concerned.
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
from sage.scenes.importers.slicing import CellRect, merge_cells, rectangle_walls

MAP_SAVER_UNKNOWN = 205
"""The grey value map_saver (and most SLAM packages' savers) write for unknown cells."""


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


def unknown_grey_warning(
    value: np.ndarray, alpha: np.ndarray | None, meta: MapMetadata
) -> tuple[str, str] | None:
    """(the YAML key to blame, a warning) when the thresholds read map_saver's unknown grey as free or
    occupied and the image has such pixels; None otherwise (and in ``raw`` mode, where 205 is over
    100: unknown)."""
    if meta.mode == "raw":
        return None
    grey = value == MAP_SAVER_UNKNOWN
    if alpha is not None:
        grey &= alpha != 0
    count = int(grey.sum())
    reading = int(map_occupancy(np.array([[MAP_SAVER_UNKNOWN]], dtype=np.uint8), None, meta)[0, 0])
    if count == 0 or reading == UNKNOWN:
        return None
    p = MAP_SAVER_UNKNOWN / 255.0 if meta.negate else (255.0 - MAP_SAVER_UNKNOWN) / 255.0
    area = count * meta.resolution**2
    if reading == OCCUPIED:
        rule = (
            f"occupied_thresh {meta.occupied_thresh} reads as occupied (p = {p:.3f} > {meta.occupied_thresh})"
        )
        fix = f"raise occupied_thresh above {p:.3f}"
        effect, key = "walls", "occupied_thresh"
    elif meta.mode == "scale" and p >= meta.free_thresh:
        rule = f"scale mode reads as free (between the thresholds, a cost, not unknown; p = {p:.3f})"
        fix = "use mode: trinary"
        effect, key = "floor the robot may drive on", "mode"
    else:
        rule = f"free_thresh {meta.free_thresh} reads as free (p = {p:.3f} < {meta.free_thresh})"
        fix = f"lower free_thresh below {p:.3f} (map_server's default is 0.196)"
        effect, key = "floor the robot may drive on", "free_thresh"
    return key, (
        f"{count} pixels ({area:.1f} m²) hold map_saver's unknown grey {MAP_SAVER_UNKNOWN}, which {rule}: "
        f"they become {effect}, as in map_server. If they are unknown, {fix} in the YAML"
    )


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
    if config.unknown_cells == "solid":
        solid |= occupancy == UNKNOWN
    res = meta.resolution
    ox, oy, yaw = meta.origin
    max_cells = max(1, math.floor(config.max_wall_thickness_m / res + 1e-9))
    walls = rectangle_walls(merge_cells(solid, max_cells), (ox, oy), res, config.wall_height_m, yaw)
    if not rooms:
        h, w = occupancy.shape
        floor: list[CellRect] = [(0, h, 0, w)]
        if config.unknown_cells == "unknown":
            floor = merge_cells(occupancy == FREE, max(h, w))
            if not floor:
                raise ValueError("the map has no free cells: with --unknown-cells unknown there is no floor")
        rooms = [
            Room(
                id=k + 1,
                room_type=config.default_room_type,
                polygon_xy=_cell_polygon(rect, (ox, oy), res, yaw),
            )
            for k, rect in enumerate(floor)
        ]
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


def _cell_polygon(
    rect: CellRect, origin_xy: tuple[float, float], resolution_m: float, yaw_rad: float
) -> list[tuple[float, float]]:
    """The corners of a cell rectangle in the map frame (the grid turned by ``yaw_rad`` about its origin)."""
    r0, r1, c0, c1 = rect
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    corners = [(c0, r0), (c1, r0), (c1, r1), (c0, r1)]
    ox, oy = origin_xy
    return [
        (ox + c * x * resolution_m - s * y * resolution_m, oy + s * x * resolution_m + c * y * resolution_m)
        for x, y in corners
    ]

"""What the evaluation knows and the robot does not (DESIGN.md 5.5).

Instances with category, footprint, centroid and room; the true navigable grid (scene geometry
between the base's ground clearance and its body height, inflated by the base radius; floor coverings,
``walkable_categories``, are driven over and objects entirely above the body never touch it); geodesic distances on it by Dijkstra with
8-connectivity; success regions (navigable cells within the success distance of an instance's
footprint); visibility as pixel counts in an instance-id image. The same grid answers the motion
model's collision check, so "never passes through obstacles" means the base's disc never overlaps
the rasterised true geometry.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from matplotlib.path import Path as PolygonPath
from scipy import ndimage

from sage.common.geometry.camera import backproject
from sage.common.geometry.frames import camera_to_map
from sage.common.geometry.grid import GridGeometry
from sage.common.scene import MeshData, Room, Scene
from sage.services.sim.config import BaseConfig, GroundTruthConfig
from sage.services.sim.geometry import Solid, footprint_window, paint_footprint, rasterize, scene_solids
from sage.services.sim.navgrid import clearance_m, grid_graph, navigable_mask, near_mask

_STEP_BACK_M = 0.05
"""How far a view's surface points move back toward the camera before their room is looked up."""


@lru_cache(maxsize=8)
def _sample_grid(shape: tuple[int, ...], stride_px: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column of every ``stride_px``-th pixel of an image (read-only: shared by every frame)."""
    rows, cols = np.mgrid[0 : shape[0] : stride_px, 0 : shape[1] : stride_px]
    rows.flags.writeable = cols.flags.writeable = False
    return rows, cols


@dataclass(frozen=True)
class InstanceInfo:
    """One object instance as the evaluation sees it."""

    id: int
    category: str
    color_name: str
    centroid_xyz: tuple[float, float, float]
    bbox_min_xyz: tuple[float, float, float]
    bbox_max_xyz: tuple[float, float, float]
    footprint_xy: tuple[tuple[float, float], ...]
    room_id: int | None
    room_type: str


class GroundTruth:
    """Ground truth of one scene on a grid aligned with the SLAM map's cells."""

    def __init__(
        self,
        scene: Scene,
        config: GroundTruthConfig,
        base: BaseConfig,
        meshes: Mapping[str, MeshData] | None = None,
    ) -> None:
        self.scene = scene
        self.config = config
        self.base = base
        lo, hi = scene.bounds_xy()
        self.grid = GridGeometry.covering(lo, hi, config.resolution_m, config.margin_m)
        solids = scene_solids(scene, meshes)
        walkable = {o.id for o in scene.objects if o.category in config.walkable_categories}
        self.obstacles = rasterize(
            self.grid,
            [s for s in solids if s.instance_id not in walkable],
            base.ground_clearance_m,
            base.body_height_m,
        )
        self.room_ids = self._room_raster(scene.rooms)
        self.clearance_m = clearance_m(self.obstacles, self.grid.resolution_m)
        self.navigable = navigable_mask(
            self.obstacles, self.room_ids > 0, base.radius_m, self.grid.resolution_m
        )
        self._rooms = {r.id: r for r in scene.rooms}
        self._view_types, self._type_codes = self._room_type_raster()
        self._nearest: np.ndarray | None = None  # nearest obstacle cell of each cell, built on first contact
        by_object: dict[int, list[Solid]] = {}
        for s in solids:
            if s.instance_id:
                by_object.setdefault(s.instance_id, []).append(s)
        self._solids = by_object
        self.instances = {
            obj.id: self._instance(obj.id, obj.category, obj.color_name) for obj in scene.objects
        }

    def _room_type_raster(self) -> tuple[tuple[str, ...], np.ndarray]:
        """The room types a view can show, sorted after "" (no room), and each cell's index into them.

        Rooms of type "unknown" count as no room. One raster of small codes lets a view's cells be
        counted per room type by one ``bincount``, whatever numbers the scene gave its rooms.
        """
        types = ("", *sorted({r.room_type for r in self._rooms.values() if r.room_type != "unknown"}))
        code = {t: i for i, t in enumerate(types)}
        codes = np.zeros(self.grid.shape, dtype=np.int32)
        for rid, room in self._rooms.items():
            codes[self.room_ids == rid] = code.get(room.room_type, 0)
        return types, codes

    def _room_raster(self, rooms: Iterable[Room]) -> np.ndarray:
        gx, gy = self.grid.centers()
        points = np.column_stack([gx.ravel(), gy.ravel()])
        raster = np.zeros(self.grid.shape, dtype=np.int32)
        for room in rooms:
            inside = PolygonPath(np.asarray(room.polygon_xy)).contains_points(points).reshape(self.grid.shape)
            raster[inside & (raster == 0)] = room.id
        return raster

    def _instance(self, instance_id: int, category: str, color_name: str) -> InstanceInfo:
        solids = self._solids[instance_id]
        corners = np.vstack([s.corners_xy() for s in solids])
        lo = (*corners.min(axis=0), min(s.z_min_m for s in solids))
        hi = (*corners.max(axis=0), max(s.z_max_m for s in solids))
        centroid = tuple(float((a + b) / 2.0) for a, b in zip(lo, hi, strict=True))
        room = self.room_at(centroid[0], centroid[1])
        return InstanceInfo(
            id=instance_id,
            category=category,
            color_name=color_name,
            centroid_xyz=(centroid[0], centroid[1], centroid[2]),
            bbox_min_xyz=(float(lo[0]), float(lo[1]), float(lo[2])),
            bbox_max_xyz=(float(hi[0]), float(hi[1]), float(hi[2])),
            footprint_xy=tuple((float(x), float(y)) for x, y in _convex_hull(corners)),
            room_id=None if room is None else room.id,
            room_type="" if room is None else room.room_type,
        )

    def room_at(self, x: float, y: float) -> Room | None:
        """The room whose polygon holds the point (by its grid cell), or None outside every room."""
        iy, ix = self.grid.to_cell(x, y)
        if not self.grid.contains(iy, ix):
            return None
        rid = int(self.room_ids[iy, ix])
        return self._rooms.get(rid)

    def room_type_in_view(
        self, depth: np.ndarray, K: np.ndarray, T_map_cam: np.ndarray, stride_px: int = 4
    ) -> str:
        """The room type most of a view shows: the commonest room of its surface points, or "".

        Each sampled pixel with a return is lifted to the map and moved 5 cm back along its ray, so a
        wall counts for the room it is seen from; looking from a hallway into a bedroom gives
        "bedroom". A view with no return, or only of "unknown" rooms, gives "".
        """
        rows, cols = _sample_grid(depth.shape, stride_px)
        z = depth[::stride_px, ::stride_px]
        hit = np.isfinite(z) & (z > 0.0)
        if not hit.any():
            return ""
        points = camera_to_map(backproject(cols[hit], rows[hit], z[hit], K), T_map_cam)
        rays = points - T_map_cam[:3, 3]
        points -= _STEP_BACK_M * rays / np.maximum(np.linalg.norm(rays, axis=1, keepdims=True), 1e-9)
        iy, ix = self.grid.to_cells(points[:, :2])
        inside = (iy >= 0) & (iy < self.grid.rows) & (ix >= 0) & (ix < self.grid.cols)
        per_type = np.bincount(self._type_codes[iy[inside], ix[inside]], minlength=len(self._view_types))
        per_type[0] = 0
        best = int(np.argmax(per_type))  # the first of the commonest: ties go to the type sorted first
        return self._view_types[best] if per_type[best] > 0 else ""

    def instances_of(self, category: str) -> list[InstanceInfo]:
        return [i for i in self.instances.values() if i.category == category]

    def footprint_mask(self, instance_ids: Iterable[int]) -> np.ndarray:
        """Cells under the instances' parts (all heights), HxW bool."""
        mask = np.zeros(self.grid.shape, dtype=bool)
        for iid in instance_ids:
            if iid not in self._solids:
                raise KeyError(f"no object instance with id {iid} in scene {self.scene.name!r}")
            for s in self._solids[iid]:
                if footprint_window(self.grid, s) is not None:
                    paint_footprint(mask, self.grid, s)
        return mask

    def success_mask(self, instance_ids: Iterable[int], distance_m: float | None = None) -> np.ndarray:
        """Navigable cells within ``distance_m`` (default: the success distance) of the instances."""
        d = self.config.success_distance_m if distance_m is None else distance_m
        return self.navigable & near_mask(self.footprint_mask(instance_ids), d, self.grid.resolution_m)

    def distance_field(self, target_mask: np.ndarray) -> np.ndarray:
        """Geodesic distance (m) from every navigable cell to the nearest target cell; inf elsewhere.

        Paths run through navigable cells only (8-connected, no corner cutting); targets outside the
        navigable grid are ignored.
        """
        if target_mask.shape != self.grid.shape or target_mask.dtype != np.bool_:
            raise ValueError(
                f"target mask must be a bool array of shape {self.grid.shape}, got {target_mask.dtype} {target_mask.shape}"
            )
        cost = np.where(self.navigable, 1.0, np.inf)
        sources = np.flatnonzero(target_mask & self.navigable)
        dist, _ = grid_graph(self.grid.shape).shortest(cost, sources, self.grid.resolution_m)
        return dist

    def geodesic_distance(
        self, from_xy: tuple[float, float], target_mask: np.ndarray, snap_m: float = 0.3
    ) -> float:
        """Shortest navigable path length (m) from a point to the target cells; inf if none.

        A start outside the navigable grid (a base touching the inflation zone, say) moves to the
        nearest navigable cell within ``snap_m``, and the straight hop there is added.
        """
        field = self.distance_field(target_mask)
        return self.sample_field(field, from_xy, snap_m)

    def sample_field(self, field: np.ndarray, xy: tuple[float, float], snap_m: float = 0.3) -> float:
        """Read a distance field at a point, snapping to the nearest navigable cell within ``snap_m``."""
        x, y = xy
        iy, ix = self.grid.to_cell(x, y)
        if self.grid.contains(iy, ix) and self.navigable[iy, ix]:
            return float(field[iy, ix])
        res = self.grid.resolution_m
        r = math.ceil(snap_m / res)
        best = math.inf
        for jy in range(max(0, iy - r), min(self.grid.rows, iy + r + 1)):
            for jx in range(max(0, ix - r), min(self.grid.cols, ix + r + 1)):
                if not self.navigable[jy, jx]:
                    continue
                cx, cy = self.grid.cell_center(jy, jx)
                hop = math.hypot(cx - x, cy - y)
                if hop <= snap_m:
                    best = min(best, hop + float(field[jy, jx]))
        return best

    def clearance_at(self, x: float, y: float) -> float:
        """Distance (m) from the point's cell to the nearest true obstacle; 0 off the grid."""
        iy, ix = self.grid.to_cell(x, y)
        if not self.grid.contains(iy, ix):
            return 0.0
        return float(self.clearance_m[iy, ix])

    def contact_point(self, x: float, y: float) -> tuple[float, float]:
        """Where a base whose disc would be centred at ``(x, y)`` touches the world: the nearest true
        obstacle cell's centre, or the point itself where it leaves the building or has no obstacle near."""
        iy, ix = self.grid.to_cell(x, y)
        if not self.grid.contains(iy, ix) or self.clearance_m[iy, ix] >= self.base.radius_m:
            return x, y
        if self._nearest is None:
            self._nearest = ndimage.distance_transform_edt(
                ~self.obstacles, return_distances=False, return_indices=True
            )
        oy, ox = self._nearest[:, iy, ix]
        return self.grid.cell_center(int(oy), int(ox))

    def collides(self, x: float, y: float) -> bool:
        """Would the base's disc centred here overlap true geometry (or leave the building)?"""
        iy, ix = self.grid.to_cell(x, y)
        if not self.grid.contains(iy, ix) or self.room_ids[iy, ix] == 0:
            return True
        return bool(self.clearance_m[iy, ix] < self.base.radius_m)


def visible_pixels(instance_ids: Iterable[int], instance_id_image: np.ndarray) -> dict[int, int]:
    """How many pixels of an instance-id image show each of the given instances."""
    image = np.asarray(instance_id_image)
    if image.ndim != 2 or image.dtype != np.int32:
        raise ValueError(f"instance_id_image must be an int32 HxW array, got {image.dtype} {image.shape}")
    ids = [int(i) for i in instance_ids]
    if not ids:
        return {}
    counts = np.bincount(np.clip(image.ravel(), 0, None), minlength=max(ids) + 1)
    return {i: int(counts[i]) if 0 <= i < counts.size else 0 for i in ids}


def _convex_hull(points: np.ndarray) -> list[tuple[float, float]]:
    """Counter-clockwise convex hull (monotone chain)."""
    pts = sorted({(round(float(x), 6), round(float(y), 6)) for x, y in points})
    if len(pts) <= 2:
        return pts

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]

"""Scene geometry as solids: triangles for the ray caster and footprints on grids.

Walls and object parts become :class:`Solid` records in the map frame (instance 0 for structure).
The renderer, the lidar, the ground truth and the top-down picture all read the same solids, so what
the camera sees, what the lidar hits and what the base collides with cannot disagree.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from sage.common.geometry.grid import GridGeometry
from sage.common.scene import MeshData, Part, Scene, SceneObject, Wall, polygon_area

CYLINDER_SEGMENTS = 24
WALL_COLOR_RGB = (0.86, 0.85, 0.82)
SUBSAMPLES_PER_CELL = 3


@dataclass(frozen=True)
class Solid:
    """A box, a vertical cylinder or a mesh filling the box ``size_m`` centred at ``center_xy``.

    ``z_min_m`` is the bottom of the box; ``yaw_rad`` turns the box's x axis from the map's x axis.
    Mesh solids carry their triangles already in the map frame.
    """

    shape: str
    center_xy: tuple[float, float]
    yaw_rad: float
    size_m: tuple[float, float, float]
    z_min_m: float
    color_rgb: tuple[float, float, float]
    instance_id: int
    mesh_vertices: np.ndarray | None = None
    mesh_triangles: np.ndarray | None = None

    @property
    def z_max_m(self) -> float:
        return self.z_min_m + self.size_m[2]

    def overlaps_heights(self, z_lo_m: float, z_hi_m: float) -> bool:
        """True when the solid's box reaches into the band ``[z_lo_m, z_hi_m]`` (a plane if equal)."""
        return self.z_min_m <= z_hi_m and self.z_max_m >= z_lo_m

    def corners_xy(self) -> np.ndarray:
        """The four corners (4 x 2) of the solid's box in the map frame, counter-clockwise."""
        w, d = self.size_m[0] / 2.0, self.size_m[1] / 2.0
        local = np.array([[-w, -d], [w, -d], [w, d], [-w, d]])
        return local @ _rotation(self.yaw_rad).T + np.asarray(self.center_xy)


def _rotation(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def wall_solid(wall: Wall) -> Solid:
    """A wall as a box along its centre line."""
    (x0, y0), (x1, y1) = wall.start_xy, wall.end_xy
    length = math.hypot(x1 - x0, y1 - y0)
    return Solid(
        shape="box",
        center_xy=((x0 + x1) / 2.0, (y0 + y1) / 2.0),
        yaw_rad=math.atan2(y1 - y0, x1 - x0),
        size_m=(length, wall.thickness_m, wall.height_m),
        z_min_m=0.0,
        color_rgb=WALL_COLOR_RGB,
        instance_id=0,
    )


def part_solid(obj: SceneObject, part: Part, meshes: Mapping[str, MeshData]) -> Solid:
    """An object's part in the map frame (mesh parts are scaled into their box)."""
    rot = _rotation(obj.pose.yaw_rad)
    cx, cy = rot @ np.array(part.offset_m[:2]) + np.array([obj.pose.x_m, obj.pose.y_m])
    color = part.color_rgb if part.color_rgb is not None else obj.color_rgb
    solid = Solid(
        shape=part.shape,
        center_xy=(float(cx), float(cy)),
        yaw_rad=obj.pose.yaw_rad,
        size_m=part.size_m,
        z_min_m=obj.pose.z_m + part.offset_m[2],
        color_rgb=color,
        instance_id=obj.id,
    )
    if part.shape != "mesh":
        return solid
    if part.mesh_file is None or part.mesh_file not in meshes:
        raise ValueError(
            f"object {obj.id} ({obj.category}) needs mesh {part.mesh_file!r}, which was not loaded"
        )
    mesh = meshes[part.mesh_file]
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    extent = np.where(hi - lo > 1e-12, hi - lo, 1.0)
    unit = (mesh.vertices - lo) / extent - np.array([0.5, 0.5, 0.0])
    local = unit * np.asarray(part.size_m)
    world = np.empty_like(local)
    world[:, :2] = local[:, :2] @ rot.T + np.array(solid.center_xy)
    world[:, 2] = local[:, 2] + solid.z_min_m
    return Solid(**{**solid.__dict__, "mesh_vertices": world, "mesh_triangles": mesh.triangles})


def scene_solids(scene: Scene, meshes: Mapping[str, MeshData] | None = None) -> list[Solid]:
    """All walls and object parts of a scene, walls first."""
    meshes = meshes or {}
    solids = [wall_solid(w) for w in scene.walls]
    solids.extend(part_solid(obj, part, meshes) for obj in scene.objects for part in obj.parts)
    return solids


def solid_triangles(solid: Solid) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N x 3) and triangles (M x 3) of a solid in the map frame, outward-facing."""
    if solid.shape == "mesh":
        assert solid.mesh_vertices is not None and solid.mesh_triangles is not None
        return solid.mesh_vertices, solid.mesh_triangles
    z0, z1 = solid.z_min_m, solid.z_max_m
    if solid.shape == "box":
        ring = solid.corners_xy()
    else:
        angles = np.linspace(0.0, 2.0 * math.pi, CYLINDER_SEGMENTS, endpoint=False)
        radius = solid.size_m[0] / 2.0
        ring = np.stack([np.cos(angles), np.sin(angles)], axis=1) * radius + np.asarray(solid.center_xy)
    n = len(ring)
    bottom = np.column_stack([ring, np.full(n, z0)])
    top = np.column_stack([ring, np.full(n, z1)])
    centers = np.array([[*solid.center_xy, z0], [*solid.center_xy, z1]])
    vertices = np.vstack([bottom, top, centers])
    i = np.arange(n)
    j = (i + 1) % n
    sides = np.concatenate([np.stack([i, j, n + j], 1), np.stack([i, n + j, n + i], 1)])
    caps = np.concatenate(
        [np.stack([np.full(n, 2 * n), j, i], 1), np.stack([np.full(n, 2 * n + 1), n + i, n + j], 1)]
    )
    return vertices, np.concatenate([sides, caps])


def rasterize(
    grid: GridGeometry,
    solids: Iterable[Solid],
    z_lo_m: float,
    z_hi_m: float,
    subsamples: int = SUBSAMPLES_PER_CELL,
) -> np.ndarray:
    """Boolean HxW mask of cells touched by solids that have material between two heights.

    A cell is marked when any of ``subsamples`` x ``subsamples`` points spread over it lies inside a
    solid's footprint, which makes the mask slightly conservative (an obstacle grows by less than a
    cell) and never lets a thin wall slip between cell centres. Mesh footprints are found by casting
    vertical rays down through the height band.
    """
    mask = np.zeros(grid.shape, dtype=bool)
    for solid in solids:
        if solid.overlaps_heights(z_lo_m, z_hi_m):
            paint_footprint(mask, grid, solid, subsamples, (z_lo_m, z_hi_m))
    return mask


def paint_footprint(
    mask: np.ndarray,
    grid: GridGeometry,
    solid: Solid,
    subsamples: int = SUBSAMPLES_PER_CELL,
    z_band_m: tuple[float, float] | None = None,
) -> None:
    """Mark the solid's footprint in ``mask`` in place (see :func:`rasterize`)."""
    window = footprint_window(grid, solid)
    if window is None:
        return
    (r0, r1), (c0, c1) = window
    res = grid.resolution_m
    offsets = (np.arange(subsamples) + 0.5) / subsamples
    xs = grid.origin_x_m + (np.arange(c0, c1)[:, None] + offsets[None, :]).ravel() * res
    ys = grid.origin_y_m + (np.arange(r0, r1)[:, None] + offsets[None, :]).ravel() * res
    px, py = np.meshgrid(xs, ys)
    inside = _inside(solid, px, py, z_band_m)
    cells = inside.reshape(r1 - r0, subsamples, c1 - c0, subsamples).any(axis=(1, 3))
    mask[r0:r1, c0:c1] |= cells


def footprint_window(grid: GridGeometry, solid: Solid) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """Row and column ranges of the grid cells under the solid's bounding box (None if off the grid)."""
    corners = solid.corners_xy()
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    res = grid.resolution_m
    c0 = max(0, math.floor((lo[0] - grid.origin_x_m) / res))
    c1 = min(grid.cols, math.floor((hi[0] - grid.origin_x_m) / res) + 1)
    r0 = max(0, math.floor((lo[1] - grid.origin_y_m) / res))
    r1 = min(grid.rows, math.floor((hi[1] - grid.origin_y_m) / res) + 1)
    if c0 >= c1 or r0 >= r1:
        return None
    return (r0, r1), (c0, c1)


def _inside(solid: Solid, px: np.ndarray, py: np.ndarray, z_band_m: tuple[float, float] | None) -> np.ndarray:
    dx, dy = px - solid.center_xy[0], py - solid.center_xy[1]
    c, s = math.cos(solid.yaw_rad), math.sin(solid.yaw_rad)
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    w, d = solid.size_m[0] / 2.0, solid.size_m[1] / 2.0
    if solid.shape == "box":
        return (np.abs(lx) <= w) & (np.abs(ly) <= d)
    if solid.shape == "cylinder":
        return lx * lx + ly * ly <= w * w
    return _mesh_columns(solid, px, py, z_band_m)


def _mesh_columns(
    solid: Solid, px: np.ndarray, py: np.ndarray, z_band_m: tuple[float, float] | None
) -> np.ndarray:
    """Points whose vertical column holds mesh material within the height band.

    Material is either a surface crossing the band (a ray cast down through it hits) or the inside of
    a closed mesh at the band's bottom (Open3D's occupancy query), which covers a column that runs
    through a mesh without meeting a surface inside the band.
    """
    import open3d as o3d

    assert solid.mesh_vertices is not None and solid.mesh_triangles is not None
    z_lo, z_hi = z_band_m if z_band_m is not None else (solid.z_min_m, solid.z_max_m)
    vertices = solid.mesh_vertices.astype(np.float32)
    triangles = solid.mesh_triangles.astype(np.uint32)
    caster = o3d.t.geometry.RaycastingScene()
    caster.add_triangles(
        o3d.core.Tensor.from_numpy(vertices),
        o3d.core.Tensor.from_numpy(triangles),
    )
    rays = np.zeros((px.size, 6), dtype=np.float32)
    rays[:, 0], rays[:, 1], rays[:, 2], rays[:, 5] = px.ravel(), py.ravel(), z_hi + 1e-4, -1.0
    t_hit = caster.cast_rays(o3d.core.Tensor.from_numpy(rays))["t_hit"].numpy()
    crossing = t_hit <= (z_hi - z_lo) + 2e-4
    points = rays[:, :3].copy()
    points[:, 2] = z_lo
    inside = caster.compute_occupancy(o3d.core.Tensor.from_numpy(points)).numpy() > 0.5
    return (crossing | inside).reshape(px.shape)


def triangulate_polygon(polygon: list[tuple[float, float]]) -> np.ndarray:
    """Triangles (M x 3 vertex indices, counter-clockwise) of a simple polygon, by ear clipping."""
    pts = np.asarray(polygon, dtype=np.float64)
    order = list(range(len(pts)))
    if polygon_area(polygon) < 0:
        order.reverse()
    triangles = []
    guard = 0
    while len(order) > 3 and guard < 10 * len(pts) ** 2:
        guard += 1
        for k in range(len(order)):
            i, j, m = order[k - 1], order[k], order[(k + 1) % len(order)]
            if _cross(pts[i], pts[j], pts[m]) <= 1e-12:
                continue
            others = [o for o in order if o not in (i, j, m)]
            if any(_in_triangle(pts[o], pts[i], pts[j], pts[m]) for o in others):
                continue
            triangles.append((i, j, m))
            order.pop(k)
            break
        else:
            raise ValueError(
                "polygon is not simple (self-intersecting or degenerate); it cannot be triangulated"
            )
    triangles.append((order[0], order[1], order[2]))
    return np.asarray(triangles, dtype=np.int64)


def _cross(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def _in_triangle(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> bool:
    return _cross(a, b, p) >= 0 and _cross(b, c, p) >= 0 and _cross(c, a, p) >= 0

"""Where success is possible: navigable cells near a target from which that target is in view.

The standard success needs the base within the success distance of a target's footprint *and* that
instance visible in the final frame, so SPL's shortest path (thesis eq. 41, DESIGN.md section 7) runs
to the nearest cell where both can hold. Rendering the camera from every candidate cell would cost a
frame each; instead each candidate casts rays from the camera's optical centre (facing the point, so
only the vertical field of view limits it) to points spread through the instance's bounding box. A
cell is in view of an instance when at least ``MIN_POINTS_IN_VIEW`` rays reach that instance first.
At the success distance one pixel spans about 5 mm, so a surface patch a ray reaches covers far more
than the judge's 200-pixel visibility floor; the test errs little either way, and only in where the
shortest path ends."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sage.services.sim.core import SimCore
from sage.services.sim.ground_truth import InstanceInfo

POINTS_PER_AXIS = 3
"""Sample points per bounding-box axis (3 x 3 x 3 per instance), inset from the faces."""
MIN_POINTS_IN_VIEW = 2
"""Rays that must reach the target first for a cell to count as in view."""
_INSET = 0.15


@dataclass(frozen=True)
class SuccessRegion:
    """Cells (ground-truth grid, HxW bool) from which success is possible, and how they were found.

    ``in_view`` is False when no cell near the targets had one in view; the region is then the
    distance criterion alone (and even the oracle cannot succeed there).
    """

    mask: np.ndarray
    in_view: bool


def box_points(instance: InstanceInfo, per_axis: int = POINTS_PER_AXIS) -> np.ndarray:
    """(per_axis**3, 3) points spread through the instance's bounding box, inset from its faces."""
    lo, hi = np.asarray(instance.bbox_min_xyz), np.asarray(instance.bbox_max_xyz)
    steps = np.linspace(_INSET, 1.0 - _INSET, per_axis)
    grid = np.stack(np.meshgrid(steps, steps, steps, indexing="ij"), axis=-1).reshape(-1, 3)
    return lo + grid * (hi - lo)


def in_view_mask(sim: SimCore, target: InstanceInfo, candidates: np.ndarray) -> np.ndarray:
    """Which ``candidates`` cells (HxW bool) see ``target`` within the camera's vertical field of view."""
    cells = np.flatnonzero(candidates)
    out = np.zeros(candidates.shape, dtype=bool)
    if cells.size == 0:
        return out
    grid, camera = sim.ground_truth.grid, sim.config.camera
    eye_x, eye_y = grid.cell_centers(*np.divmod(cells, grid.cols))
    eye = np.column_stack([eye_x, eye_y, np.full(cells.size, camera.mount_height_m)])
    half_vfov = math.atan(math.tan(math.radians(camera.hfov_deg) / 2.0) * camera.height_px / camera.width_px)
    direction = box_points(target)[None, :, :] - eye[:, None, :]
    horizontal = np.hypot(direction[..., 0], direction[..., 1])
    within = np.abs(np.arctan2(direction[..., 2], horizontal)) <= half_vfov
    rays = np.concatenate([np.broadcast_to(eye[:, None, :], direction.shape), direction], axis=-1)
    cast = sim.raycaster.cast(rays.reshape(-1, 6).astype(np.float32))
    first = sim.raycaster.triangle_instance[cast.triangle].reshape(direction.shape[:2]) == target.id
    out.ravel()[cells] = (first & within).sum(axis=1) >= MIN_POINTS_IN_VIEW
    return out


def target_instances(sim: SimCore, categories: str | Sequence[str]) -> list[InstanceInfo]:
    """Every instance of the category (or of any of the categories, an open-vocabulary target's)."""
    wanted = (categories,) if isinstance(categories, str) else tuple(categories)
    found = [i for c in dict.fromkeys(wanted) for i in sim.ground_truth.instances_of(c)]
    if not found:
        names = " or ".join(repr(c) for c in wanted)
        raise ValueError(f"category {names} is not in scene {sim.scene.name!r}")
    return found


def success_region(sim: SimCore, categories: str | Sequence[str], margin_m: float = 0.0) -> SuccessRegion:
    """Navigable cells within the success distance (less ``margin_m``) of an instance of the
    categories with *that* instance in view (as the judge asks of the final pose); the distance
    criterion alone where no such cell exists."""
    gt = sim.ground_truth
    targets = target_instances(sim, categories)
    distance = gt.config.success_distance_m - margin_m
    near = np.zeros(gt.grid.shape, dtype=bool)
    seen = np.zeros(gt.grid.shape, dtype=bool)
    for target in targets:
        near_one = gt.success_mask([target.id], distance)
        near |= near_one
        seen |= in_view_mask(sim, target, near_one)
    return SuccessRegion(seen, True) if seen.any() else SuccessRegion(near, False)

"""The ApproachPoseAdjustor of the behavior tree (thesis section 3.6): a reachable goal pose for a node.

Objects (detections, memory nodes) usually sit on occupied cells of the SLAM map, and frontier centroids
can fall next to walls, so the node's own position is often not a valid navigation goal. The adjustor looks
for a free cell that keeps the robot's clearance from every obstacle within a ring around the node and,
for objects, preferably has a clear line of sight to it, then faces the node from there. It returns None
when no cell qualifies; the caller then uses the node's own position, as the thesis does.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from sage.common.geometry.grid import FREE, GridGeometry

from .grid import disk_cells, segment_clear

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Pose2D:
    """A goal pose in the map frame."""

    x_m: float
    y_m: float
    yaw_rad: float


def approach_pose(
    occupancy: np.ndarray,
    geometry: GridGeometry,
    obstacle_distance_m: np.ndarray,
    target_xy: tuple[float, float],
    robot_xy: tuple[float, float],
    min_distance_m: float,
    max_distance_m: float,
    clearance_m: float,
    prefer: Literal["robot", "target"],
    line_of_sight: bool,
    los_ignore_m: float,
) -> Pose2D | None:
    """A free, safe cell at ``min_distance_m`` to ``max_distance_m`` from the target, facing the target.

    ``prefer="robot"`` picks the qualifying cell nearest to the robot (approaching an object: stop on
    the near side); ``prefer="target"`` the one nearest to the target (reaching a frontier). With
    ``line_of_sight``, cells that see the target are preferred; if none does, any safe cell of the ring.
    """
    target = np.asarray(target_xy, dtype=np.float64).reshape(1, 2)
    rows, cols, valid, dist = disk_cells(geometry, target, max_distance_m)
    rows, cols, valid, dist = rows[0], cols[0], valid[0], dist[0]
    ok = valid & (dist >= min_distance_m)
    ok &= occupancy[rows, cols] == FREE
    ok &= obstacle_distance_m[rows, cols] >= clearance_m
    if not ok.any():
        return None
    rows, cols, dist = rows[ok], cols[ok], dist[ok]
    xs, ys = geometry.cell_centers(rows, cols)
    cells_xy = np.stack([xs, ys], axis=1)
    if line_of_sight:
        clear = segment_clear(
            occupancy, geometry, cells_xy, np.repeat(target, cells_xy.shape[0], axis=0), los_ignore_m
        )
        if clear.any():
            cells_xy, dist = cells_xy[clear], dist[clear]
        else:
            # A large object blocks its own line of sight beyond the ignored footprint: a safe cell in
            # the ring is still a better goal than the object's centre, which lies on occupied cells.
            log.debug("no cell in line of sight of (%.2f, %.2f); using the ring without it", *target_xy)
    to_robot = np.hypot(cells_xy[:, 0] - robot_xy[0], cells_xy[:, 1] - robot_xy[1])
    key = to_robot if prefer == "robot" else dist
    best = int(np.argmin(key))
    x, y = float(cells_xy[best, 0]), float(cells_xy[best, 1])
    return Pose2D(x, y, facing((x, y), target_xy, robot_xy, geometry.resolution_m))


def facing(
    from_xy: tuple[float, float], target_xy: tuple[float, float], robot_xy: tuple[float, float], eps_m: float
) -> float:
    """Yaw looking from ``from_xy`` at the target; if they coincide, the robot's direction of travel."""
    dx, dy = target_xy[0] - from_xy[0], target_xy[1] - from_xy[1]
    if math.hypot(dx, dy) < eps_m:
        dx, dy = target_xy[0] - robot_xy[0], target_xy[1] - robot_xy[1]
    return math.atan2(dy, dx)

"""The task's exploration map and its inflated version (thesis section 3.2, "Exploration Occupancy Maps").

The SLAM map says what the lidar has mapped; the exploration map says what the *camera* has looked at
during the current task, which is what frontiers must be computed on (a room the lidar mapped but the
camera never faced may still hide the target). It is derived from the SLAM grid by ray casting the
camera's field of view from every pose recorded in the current task:

* SLAM-free cells reached by a ray, or within ``footprint_radius_m`` of a recorded pose, are explored
  free (0),
* SLAM-occupied cells a ray stops at are explored occupied (100),
* everything else is unknown (-1).

What is stored is the "seen" mask; the values above are read from the current SLAM grid when the map is
asked for, so a cell the SLAM map later reclassifies is reported with its new class. Poses are cast
incrementally as they arrive; :meth:`ExplorationMap.rebuild` casts all recorded poses again from scratch
and gives the same map as long as the SLAM grid's occupied cells did not move in between (rays are
occluded by the occupied cells at the time they were cast). A new task clears poses and map.
"""

from __future__ import annotations

import math

import numpy as np

from sage.common.geometry.frames import wrap_angle
from sage.common.geometry.grid import FREE, OCCUPIED, UNKNOWN, GridGeometry

from .config import ExplorationMapConfig
from .grid import Box, disk_offsets, remap, union_boxes
from .visibility import Caster


class ExplorationMap:
    """Seen-by-the-camera mask over the SLAM grid, grown from the poses recorded in the current task.

    ``seen_box`` bounds every seen cell; :meth:`take_changed` returns the box of cells whose "seen"
    state may have changed since it was last called, so that frontiers are recomputed only there.
    """

    def __init__(self, config: ExplorationMapConfig, camera_hfov_deg: float) -> None:
        self.config = config
        self.hfov_rad = math.radians(camera_hfov_deg)
        self.poses: list[tuple[float, float, float]] = []
        self.geometry: GridGeometry | None = None
        self.seen: np.ndarray | None = None
        self.seen_box: Box | None = None
        self._changed: Box | None = None
        self._n_cast = 0

    def reset(self) -> None:
        """Forget every recorded pose and everything seen (start of a new task)."""
        self.poses.clear()
        self._n_cast = 0
        self._changed = union_boxes(self._changed, self.seen_box)
        self.seen_box = None
        if self.seen is not None:
            self.seen[:] = False

    def take_changed(self) -> Box | None:
        """The box of cells changed since the last call (None: nothing changed), and start afresh."""
        changed, self._changed = self._changed, None
        return changed

    def record_pose(self, x_m: float, y_m: float, yaw_rad: float) -> bool:
        """Record a base pose if it moved or turned enough since the last recorded one."""
        if self.poses:
            px, py, pyaw = self.poses[-1]
            moved = math.hypot(x_m - px, y_m - py) >= self.config.pose_min_translation_m
            turned = abs(float(wrap_angle(yaw_rad - pyaw))) >= math.radians(self.config.pose_min_rotation_deg)
            if not (moved or turned):
                return False
        self.poses.append((float(x_m), float(y_m), float(yaw_rad)))
        return True

    def set_geometry(self, geometry: GridGeometry) -> None:
        """Follow the SLAM grid when it grows or moves; without a whole-cell shift, cast everything again."""
        if geometry == self.geometry:
            return
        shift = None
        if self.geometry is not None and self.seen is not None:
            shift = self.geometry.cell_shift_to(geometry)
        if shift is None or self.seen is None or self.geometry is None:
            self.seen = np.zeros(geometry.shape, dtype=bool)
            self.seen_box = None
            self._n_cast = 0
        else:
            self.seen = remap(self.seen, self.geometry, geometry, False)
            if self.seen_box is not None:
                dr, dc = shift
                r0, r1, c0, c1 = self.seen_box
                box = (
                    max(0, r0 + dr),
                    min(geometry.rows - 1, r1 + dr),
                    max(0, c0 + dc),
                    min(geometry.cols - 1, c1 + dc),
                )
                self.seen_box = box if box[0] <= box[1] and box[2] <= box[3] else None
        self.geometry = geometry
        self._changed = (0, geometry.rows - 1, 0, geometry.cols - 1)

    def cast_pending(self, occupancy: np.ndarray, caster: Caster) -> int:
        """Cast the recorded poses not cast yet; returns how many were cast."""
        if self.seen is None or self.geometry is None:
            return 0
        pending = self.poses[self._n_cast :]
        dr, dc, _ = disk_offsets(self.config.footprint_radius_m, self.geometry.resolution_m)
        for x, y, yaw in pending:
            cells = caster.cast(occupancy, self.geometry, x, y, yaw, self.hfov_rad, self.config.max_range_m)
            self.seen[cells.rows, cells.cols] = True
            box = cells.bounding_box()
            row, col = self.geometry.to_cell(x, y)
            rows, cols = row + dr, col + dc
            inside = (rows >= 0) & (rows < self.geometry.rows) & (cols >= 0) & (cols < self.geometry.cols)
            if inside.any():
                rows, cols = rows[inside], cols[inside]
                self.seen[rows, cols] = True
                box = union_boxes(box, (int(rows.min()), int(rows.max()), int(cols.min()), int(cols.max())))
            self.seen_box = union_boxes(self.seen_box, box)
            self._changed = union_boxes(self._changed, box)
        self._n_cast = len(self.poses)
        return len(pending)

    def rebuild(self, occupancy: np.ndarray, caster: Caster) -> None:
        """Cast every recorded pose again from scratch against the given SLAM grid."""
        if self.seen is None:
            return
        self.seen[:] = False
        self._changed = union_boxes(self._changed, self.seen_box)
        self.seen_box = None
        self._n_cast = 0
        self.cast_pending(occupancy, caster)

    def grid(self, occupancy: np.ndarray) -> np.ndarray:
        """The exploration map as an int8 occupancy grid (-1 unknown, 0 free, 100 occupied)."""
        if self.seen is None:
            return np.full(occupancy.shape, UNKNOWN, dtype=np.int8)
        return explored_values(occupancy, self.seen)


def explored_values(occupancy: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """Exploration map values from SLAM values and the seen mask (same shape, any window of both)."""
    out = np.full(occupancy.shape, UNKNOWN, dtype=np.int8)
    out[seen & (occupancy == FREE)] = FREE
    out[seen & (occupancy == OCCUPIED)] = OCCUPIED
    return out


def inflated_values(
    explored: np.ndarray, obstacle_distance_m: np.ndarray, inflation_radius_m: float
) -> np.ndarray:
    """The inflated map: explored values with every cell within the inflation radius of a SLAM obstacle occupied.

    Inflating by robot radius plus margin removes free passages too narrow for the base and the free
    strips along walls, where the exploration map's ragged edge would otherwise produce spurious
    frontiers. Obstacles the camera has not seen count as well: a wall is a wall.
    """
    out = explored.copy()
    out[obstacle_distance_m <= inflation_radius_m] = OCCUPIED
    return out

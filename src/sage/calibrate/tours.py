"""Search-like view sequences through a generated home, for the per-query detector calibration.

A tour is what a searching robot's camera sees: it starts where the simulator puts the base, turns
once on the spot (the observation routine), then drives to the middle of one room after another (the
nearest unvisited one by geodesic distance, as a frontier explorer would) and turns once in each.
Views are taken at the detector's rate while driving at the base's speed limit and turning at its
turn-rate limit, so a tour has the spacing of views a real search gives the detector (0.14 m or 0.43
rad apart at 3.5 Hz, 0.5 m/s, 1.5 rad/s). Paths are geodesic on the simulator's true navigable grid.
"""

from __future__ import annotations

import math

import numpy as np

from sage.services.sim.core import SimCore
from sage.services.sim.navgrid import grid_graph, trace_path

Pose2D = tuple[float, float, float]
LOOK_AHEAD_M = 0.5
"""The camera faces the path point this far ahead (a robot looks where it drives)."""


def room_anchors(sim: SimCore) -> dict[int, int]:
    """Per room, the flat index of its navigable cell farthest from any obstacle (its open middle)."""
    gt = sim.ground_truth
    anchors = {}
    for room in sim.scene.rooms:
        cells = np.flatnonzero((gt.room_ids == room.id).ravel() & gt.navigable.ravel())
        if cells.size:
            anchors[room.id] = int(cells[np.argmax(gt.clearance_m.ravel()[cells])])
    return anchors


def spin(x: float, y: float, yaw: float, step_rad: float) -> list[Pose2D]:
    """Views of one full turn on the spot, counter-clockwise from ``yaw``."""
    n = max(1, math.ceil(2.0 * math.pi / step_rad))
    return [(x, y, yaw + k * 2.0 * math.pi / n) for k in range(n)]


def drive(points_xy: np.ndarray, step_m: float) -> list[Pose2D]:
    """Views every ``step_m`` along a polyline, each facing the point ``LOOK_AHEAD_M`` further on."""
    seg = np.hypot(*np.diff(points_xy, axis=0).T)
    along = np.concatenate([[0.0], np.cumsum(seg)])
    if along[-1] <= 0.0:
        return []
    stations = np.arange(step_m, along[-1] + 1e-9, step_m)
    xs, ys = np.interp(stations, along, points_xy[:, 0]), np.interp(stations, along, points_xy[:, 1])
    ahead = np.minimum(stations + LOOK_AHEAD_M, along[-1])
    ax, ay = np.interp(ahead, along, points_xy[:, 0]), np.interp(ahead, along, points_xy[:, 1])
    poses: list[Pose2D] = []
    yaw = math.atan2(float(ay[0] - ys[0]), float(ax[0] - xs[0]))
    for x, y, tx, ty in zip(xs, ys, ax, ay, strict=True):
        if math.hypot(tx - x, ty - y) > 1e-6:
            yaw = math.atan2(float(ty - y), float(tx - x))
        poses.append((float(x), float(y), yaw))
    return poses


def tour(sim: SimCore, rooms: int, rate_hz: float, speed_mps: float, turn_radps: float) -> list[Pose2D]:
    """Camera base poses of a tour from the simulator's start pose through ``rooms`` rooms.

    The first room is the start's own (the first turn happens there); each further leg goes to the
    nearest unvisited room anchor reachable from where the last one ended.
    """
    gt = sim.ground_truth
    x, y, yaw = sim.base_pose()
    step_m, step_rad = speed_mps / rate_hz, turn_radps / rate_hz
    poses = spin(x, y, yaw, step_rad)
    anchors = room_anchors(sim)
    start_room = gt.room_at(x, y)
    visited = {start_room.id} if start_room is not None else set()
    cost = np.where(gt.navigable, 1.0, np.inf)
    while len(visited) < rooms:
        iy, ix = gt.grid.to_cell(x, y)
        if not (gt.grid.contains(iy, ix) and gt.navigable[iy, ix]):
            break
        source = np.ravel_multi_index((iy, ix), gt.grid.shape)
        dist, pred = grid_graph(gt.grid.shape).shortest(
            cost, np.array([source]), gt.grid.resolution_m, predecessors=True
        )
        assert pred is not None  # asked for
        reachable = {r: c for r, c in anchors.items() if r not in visited and np.isfinite(dist.ravel()[c])}
        if not reachable:
            break
        room_id = min(sorted(reachable), key=lambda r: dist.ravel()[reachable[r]])
        cells = trace_path(pred.ravel(), reachable[room_id], int(source))
        rows, cols = np.unravel_index(np.array(cells), gt.grid.shape)
        centres = np.array([gt.grid.cell_center(int(r), int(c)) for r, c in zip(rows, cols, strict=True)])
        centres[0] = (x, y)
        leg = drive(centres, step_m)
        poses.extend(leg)
        x, y = float(centres[-1, 0]), float(centres[-1, 1])
        yaw = leg[-1][2] if leg else yaw
        poses.extend(spin(x, y, yaw, step_rad))
        visited.add(room_id)
    return poses

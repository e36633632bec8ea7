"""navigate_to_pose and spin for a differential-drive base (DESIGN.md 5.4), Nav2-like.

* **Costmap** from the SLAM map: occupied cells are lethal out to the base radius plus a padding;
  beyond, the cost per metre decays exponentially to 1 at ``path_cost_radius_m`` (like Nav2's inflation
  layer; the coordinator's own goal-ranking costmap is a different quantity). Unknown cells are traversable at ``unknown_cost`` per metre (Nav2's ``allow_unknown``), or
  not at all: the robot plans on the map it has built, and goals at frontiers lie next to unknown space.
* **Planner**: Dijkstra over the 8-connected costmap (the A* special case with a zero heuristic, run
  vectorised in scipy over the whole grid in one call). A goal in a lethal cell moves to the nearest
  reachable cell within ``planner_goal_tolerance_m``; a start inside the lethal zone (after a close
  pass or pose noise) first steps to the nearest free cell.
* **Controller**: follows a look-ahead point on the path, turning in place when it lies far off the
  heading, slowing down near the goal; then turns to the goal yaw if one was given.
* **Actions** end ``succeeded``, ``failed`` (reason ``no_path``, ``blocked``, ``goal_outside_map``,
  ``goal_in_obstacle``), ``timeout`` or ``canceled`` (``canceled`` or ``preempted`` by a new action).
  The path is checked after each map update and replanned when it runs into a lethal cell, and at
  most every ``replan_period_s`` when the map has changed; a base blocked by true geometry for
  ``blocked_timeout_s`` fails ``blocked``.
* **Bump layer**: the lidar's scan plane misses what overhangs it (a chair seat, a table top), so the
  SLAM map can show free space the base cannot enter. Where the base bumps into something, the true
  obstacle cell it touched is marked occupied for every later plan (like Nav2's bumper and range layers) and
  the path is replanned at once, so the robot goes around instead of pushing into the same spot until
  the action fails.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal, Protocol

import numpy as np
from scipy.spatial import cKDTree

from sage.common.geometry.frames import wrap_angle
from sage.common.geometry.grid import OCCUPIED, UNKNOWN, GridGeometry
from sage.services.sim.config import BaseConfig, NavigationConfig
from sage.services.sim.navgrid import clearance_m, grid_graph, trace_path

ActionState = Literal["running", "succeeded", "failed", "timeout", "canceled"]
ActionKind = Literal["goto", "spin"]
ESCAPE_RADIUS_M = 0.6
ESCAPE_COST = 50.0


@dataclass(frozen=True)
class ActionStatus:
    """Where a navigation action stands; ``reason`` is a short code, ``message`` says it for people."""

    action_id: int
    kind: ActionKind
    state: ActionState
    reason: str = ""
    message: str = ""
    path_length_m: float = 0.0
    started_s: float = 0.0
    ended_s: float | None = None

    @property
    def done(self) -> bool:
        return self.state != "running"


@dataclass(frozen=True)
class Costmap:
    """Cost per metre of entering each cell (inf: lethal or forbidden) on the SLAM map's grid."""

    grid: GridGeometry
    cost_per_m: np.ndarray
    lethal: np.ndarray
    occupied: np.ndarray


def build_costmap(
    occupancy: np.ndarray, grid: GridGeometry, base: BaseConfig, nav: NavigationConfig
) -> Costmap:
    """Inflate the SLAM map into a costmap (see the module docstring)."""
    if occupancy.shape != grid.shape or occupancy.dtype != np.int8:
        raise ValueError(
            f"occupancy must be int8 of shape {grid.shape}, got {occupancy.dtype} {occupancy.shape}"
        )
    occupied = occupancy == OCCUPIED
    clearance = clearance_m(occupied, grid.resolution_m)
    lethal_m = base.radius_m + nav.lethal_padding_m
    lethal = clearance < lethal_m
    with np.errstate(over="ignore"):
        decay = nav.path_cost_weight * np.exp(-nav.path_cost_decay_per_m * (clearance - lethal_m))
    cost = 1.0 + np.where(clearance < nav.path_cost_radius_m, decay, 0.0)
    unknown = occupancy == UNKNOWN
    cost = np.where(unknown, cost * nav.unknown_cost if nav.unknown_traversable else np.inf, cost)
    cost[lethal] = np.inf
    return Costmap(grid=grid, cost_per_m=cost, lethal=lethal, occupied=occupied)


class PlanningError(Exception):
    """No plan: ``reason`` is the action failure code."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason
        self.message = message


def plan_path(
    costmap: Costmap, start_xy: tuple[float, float], goal_xy: tuple[float, float], goal_tolerance_m: float
) -> np.ndarray:
    """Waypoints (N x 2, map frame) from the start to the goal, or :class:`PlanningError`."""
    grid = costmap.grid
    gy, gx = grid.to_cell(*goal_xy)
    if not grid.contains(gy, gx):
        raise PlanningError("goal_outside_map", f"goal {goal_xy} lies outside the map")
    sy, sx = grid.to_cell(*start_xy)
    if not grid.contains(sy, sx):
        raise PlanningError("no_path", f"start {start_xy} lies outside the map")
    cost = costmap.cost_per_m
    if not np.isfinite(cost[sy, sx]):
        cost = _escape_costs(costmap, sy, sx)
    start = sy * grid.cols + sx
    dist, pred = grid_graph(grid.shape).shortest(
        cost, np.array([start]), grid.resolution_m, predecessors=True
    )
    assert pred is not None
    goal_exact = bool(np.isfinite(dist[gy, gx]))
    if goal_exact:
        target = (gy, gx)
    else:
        near = _nearest_cell(np.isfinite(dist), gy, gx, grid, goal_tolerance_m)
        if near is None:
            if costmap.lethal[gy, gx]:
                raise PlanningError("goal_in_obstacle", f"goal {goal_xy} lies in an obstacle on the map")
            raise PlanningError("no_path", f"no path on the map from {start_xy} to {goal_xy}")
        target = near
    cells = trace_path(pred, target[0] * grid.cols + target[1], start)
    rows, cols = np.divmod(np.asarray(cells), grid.cols)
    xs, ys = grid.cell_centers(rows, cols)
    points = [start_xy, *zip(xs.tolist(), ys.tolist(), strict=True)]
    if goal_exact:
        points[-1] = goal_xy
    return np.asarray(points, dtype=np.float64)


def _escape_costs(costmap: Costmap, sy: int, sx: int) -> np.ndarray:
    """Costs that let a base inside the lethal zone leave it: lethal cells near it (but not occupied
    ones) become expensive instead of forbidden, so the plan's first stretch is the cheapest way out."""
    grid = costmap.grid
    r = math.ceil(ESCAPE_RADIUS_M / grid.resolution_m)
    y0, y1 = max(0, sy - r), min(grid.rows, sy + r + 1)
    x0, x1 = max(0, sx - r), min(grid.cols, sx + r + 1)
    yy, xx = np.mgrid[y0:y1, x0:x1]
    near = (yy - sy) ** 2 + (xx - sx) ** 2 <= r * r
    cost = costmap.cost_per_m.copy()
    window = cost[y0:y1, x0:x1]
    passable = near & costmap.lethal[y0:y1, x0:x1] & ~costmap.occupied[y0:y1, x0:x1]
    window[passable] = ESCAPE_COST
    return cost


def _nearest_cell(
    allowed: np.ndarray, iy: int, ix: int, grid: GridGeometry, radius_m: float
) -> tuple[int, int] | None:
    r = math.ceil(radius_m / grid.resolution_m)
    y0, y1 = max(0, iy - r), min(grid.rows, iy + r + 1)
    x0, x1 = max(0, ix - r), min(grid.cols, ix + r + 1)
    window = allowed[y0:y1, x0:x1]
    if not window.any():
        return None
    yy, xx = np.nonzero(window)
    d2 = (yy + y0 - iy) ** 2 + (xx + x0 - ix) ** 2
    k = int(np.argmin(d2))
    if d2[k] * grid.resolution_m**2 > radius_m**2 + 1e-12:
        return None
    return int(yy[k] + y0), int(xx[k] + x0)


class PathFollower:
    """Look-ahead path following for a differential-drive base."""

    def __init__(self, path: np.ndarray, nav: NavigationConfig, base: BaseConfig) -> None:
        self.path = path
        self.nav = nav
        self.base = base
        self.index = 0

    @property
    def goal(self) -> tuple[float, float]:
        return float(self.path[-1, 0]), float(self.path[-1, 1])

    def remaining(self) -> np.ndarray:
        return self.path[self.index :]

    def command(self, pose: tuple[float, float, float]) -> tuple[float, float] | None:
        """``(v, w)`` toward the look-ahead point, or None once within the goal tolerance."""
        x, y, yaw = pose
        gx, gy = self.goal
        to_goal = math.hypot(gx - x, gy - y)
        if to_goal <= self.nav.xy_goal_tolerance_m:
            return None
        ahead = self.path[self.index : self.index + 200]
        d = np.hypot(ahead[:, 0] - x, ahead[:, 1] - y)
        self.index += int(np.argmin(d))
        beyond = np.nonzero(d[int(np.argmin(d)) :] >= self.nav.lookahead_m)[0]
        carrot = self.path[self.index + int(beyond[0])] if beyond.size else self.path[-1]
        alpha = wrap_angle(math.atan2(carrot[1] - y, carrot[0] - x) - yaw)
        w_max, v_max = self.base.max_angular_speed_radps, self.base.max_linear_speed_mps
        w = max(-w_max, min(w_max, self.nav.heading_gain_per_s * alpha))
        if abs(alpha) > self.nav.rotate_in_place_above_rad:
            return 0.0, w
        v = v_max * min(1.0, to_goal / self.nav.slowdown_distance_m) * math.cos(alpha)
        return max(v, 0.05 * v_max), w


@dataclass
class _Action:
    status: ActionStatus
    timeout_s: float
    goal_xy: tuple[float, float] = (0.0, 0.0)
    goal_yaw: float | None = None
    follower: PathFollower | None = None
    aligning: bool = False
    remaining_rad: float = 0.0
    planned_s: float = 0.0
    checked_map_version: int = -1
    blocked_since_s: float | None = None


class MapSource(Protocol):
    """The SLAM map as navigation reads it: a scan counter that changes with the map, and the grid."""

    @property
    def scans(self) -> int: ...

    def occupancy(self) -> np.ndarray: ...


def path_blocked(occupancy: np.ndarray, grid: GridGeometry, points: np.ndarray, lethal_m: float) -> bool:
    """Does any point's cell lie within the lethal zone of an occupied cell (as in the costmap)?

    Only occupied cells near the points are looked at, through a k-d tree, so checking a path after
    each map update costs far less than rebuilding the costmap.
    """
    if points.size == 0:
        return False
    res = grid.resolution_m
    iy, ix = grid.to_cells(points)
    reach = math.ceil(lethal_m / res) + 2
    y0, y1 = max(0, int(iy.min()) - reach), min(grid.rows, int(iy.max()) + reach + 1)
    x0, x1 = max(0, int(ix.min()) - reach), min(grid.cols, int(ix.max()) + reach + 1)
    if y0 >= y1 or x0 >= x1:
        return False
    oy, ox = np.nonzero(occupancy[y0:y1, x0:x1] == OCCUPIED)
    if oy.size == 0:
        return False
    tree = cKDTree(np.column_stack([oy + y0, ox + x0]).astype(np.float64))
    dist, _ = tree.query(
        np.column_stack([iy, ix]).astype(np.float64), distance_upper_bound=lethal_m / res + 0.5
    )
    return bool(np.isfinite(dist).any())


class Navigator:
    """Runs one navigation action at a time on the SLAM map and turns it into velocity commands."""

    def __init__(
        self, nav: NavigationConfig, base: BaseConfig, grid: GridGeometry, slam_map: MapSource
    ) -> None:
        self.nav = nav
        self.base = base
        self.grid = grid
        self._map = slam_map
        self._costmap: tuple[Costmap, int] | None = None
        self._actions: dict[int, _Action] = {}
        self._active: int | None = None
        self._next_id = 1
        self._bumps: set[tuple[int, int]] = set()

    @property
    def _version(self) -> int:
        """Changes whenever the map the planner sees changes: a new scan or a new bump."""
        return self._map.scans + len(self._bumps)

    def occupancy(self) -> np.ndarray:
        """The SLAM map with the bump layer marked occupied: what plans and path checks use."""
        occupancy = self._map.occupancy()
        if not self._bumps:
            return occupancy
        marked = occupancy.copy()
        rows, cols = zip(*self._bumps, strict=True)
        marked[list(rows), list(cols)] = OCCUPIED
        return marked

    def costmap(self) -> tuple[Costmap, int]:
        """The costmap of the current SLAM map and bump layer, and the version it was built from (cached)."""
        version = self._version
        if self._costmap is None or self._costmap[1] != version:
            self._costmap = (build_costmap(self.occupancy(), self.grid, self.base, self.nav), version)
        return self._costmap

    @property
    def active(self) -> int | None:
        return self._active

    def status(self, action_id: int) -> ActionStatus:
        if action_id not in self._actions:
            raise KeyError(f"no navigation action with id {action_id}")
        return self._actions[action_id].status

    def goto(
        self,
        goal_xy: tuple[float, float],
        yaw: float | None,
        timeout_s: float,
        now_s: float,
        pose: tuple[float, float, float],
    ) -> int:
        """Start navigate_to_pose; plans at once (the action may end right away with a failure)."""
        action = self._start("goto", timeout_s, now_s)
        action.goal_xy, action.goal_yaw = goal_xy, yaw
        self._plan(action, pose, now_s)
        return action.status.action_id

    def spin(self, angle_rad: float, timeout_s: float, now_s: float) -> int:
        """Start an in-place rotation by ``angle_rad`` (counter-clockwise positive)."""
        action = self._start("spin", timeout_s, now_s)
        action.remaining_rad = angle_rad
        if abs(angle_rad) < 1e-9:
            self._finish(action, "succeeded", "", "nothing to turn", now_s)
        return action.status.action_id

    def cancel(self, action_id: int, now_s: float) -> ActionStatus:
        action = self._actions.get(action_id)
        if action is None:
            raise KeyError(f"no navigation action with id {action_id}")
        if not action.status.done:
            self._finish(action, "canceled", "canceled", "canceled on request", now_s)
        return action.status

    def _start(self, kind: ActionKind, timeout_s: float, now_s: float) -> _Action:
        if self._active is not None:
            old = self._actions[self._active]
            if not old.status.done:
                self._finish(old, "canceled", "preempted", "preempted by a new navigation action", now_s)
        action_id = self._next_id
        self._next_id += 1
        action = _Action(
            status=ActionStatus(action_id=action_id, kind=kind, state="running", started_s=now_s),
            timeout_s=timeout_s,
        )
        self._actions[action_id] = action
        self._active = action_id
        return action

    def _finish(self, action: _Action, state: ActionState, reason: str, message: str, now_s: float) -> None:
        action.status = replace(action.status, state=state, reason=reason, message=message, ended_s=now_s)
        if self._active == action.status.action_id:
            self._active = None

    def _plan(self, action: _Action, pose: tuple[float, float, float], now_s: float) -> bool:
        costmap, version = self.costmap()
        try:
            path = plan_path(costmap, (pose[0], pose[1]), action.goal_xy, self.nav.planner_goal_tolerance_m)
        except PlanningError as err:
            self._finish(action, "failed", err.reason, err.message, now_s)
            return False
        action.follower = PathFollower(path, self.nav, self.base)
        action.planned_s = now_s
        action.checked_map_version = version
        return True

    def command(self, pose: tuple[float, float, float], now_s: float, dt_s: float) -> tuple[float, float]:
        """Velocity ``(v, w)`` for the next ``dt_s``; updates the active action's state."""
        if self._active is None:
            return 0.0, 0.0
        action = self._actions[self._active]
        if now_s - action.status.started_s >= action.timeout_s:
            self._finish(action, "timeout", "timeout", f"not done after {action.timeout_s:.1f} s", now_s)
            return 0.0, 0.0
        if action.status.kind == "spin":
            return self._spin_command(action, now_s, dt_s)
        return self._goto_command(action, pose, now_s, dt_s)

    def _spin_command(self, action: _Action, now_s: float, dt_s: float) -> tuple[float, float]:
        if abs(action.remaining_rad) < 1e-6:
            self._finish(action, "succeeded", "", "turned", now_s)
            return 0.0, 0.0
        w = math.copysign(
            min(self.base.max_angular_speed_radps, abs(action.remaining_rad) / dt_s), action.remaining_rad
        )
        action.remaining_rad -= w * dt_s
        return 0.0, w

    def _goto_command(
        self,
        action: _Action,
        pose: tuple[float, float, float],
        now_s: float,
        dt_s: float,
    ) -> tuple[float, float]:
        if not action.aligning:
            if not self._still_valid(action, pose, now_s):
                return 0.0, 0.0
            assert action.follower is not None
            cmd = action.follower.command(pose)
            if cmd is not None:
                return cmd
            if action.goal_yaw is None:
                self._finish(action, "succeeded", "", "reached the goal", now_s)
                return 0.0, 0.0
            action.aligning = True
        assert action.goal_yaw is not None
        err = wrap_angle(action.goal_yaw - pose[2])
        if abs(err) <= self.nav.yaw_goal_tolerance_rad:
            self._finish(action, "succeeded", "", "reached the goal pose", now_s)
            return 0.0, 0.0
        w = math.copysign(min(self.base.max_angular_speed_radps, abs(err) / dt_s), err)
        return 0.0, w

    def _still_valid(self, action: _Action, pose: tuple[float, float, float], now_s: float) -> bool:
        """After a map update, replan if the path ahead now runs into a lethal cell or the plan is old."""
        version = self._version
        if version == action.checked_map_version:
            return True
        action.checked_map_version = version
        assert action.follower is not None
        lethal_m = self.base.radius_m + self.nav.lethal_padding_m
        crossing = path_blocked(self.occupancy(), self.grid, action.follower.remaining()[1:], lethal_m)
        if crossing or now_s - action.planned_s >= self.nav.replan_period_s:
            return self._plan(action, pose, now_s)
        return True

    def on_motion(
        self,
        moved_m: float,
        bumped_at: tuple[float, float] | None,
        now_s: float,
        pose: tuple[float, float, float],
        lasting: bool = True,
    ) -> None:
        """Account a sub-step's motion: path length, the bump layer, and the timer that fails a stuck base.

        ``bumped_at`` is the point the base ran into when true geometry stopped it (None: not blocked);
        ``lasting``: it stays there (marked in the bump layer), unlike another robot, which moves on and
        which the lidar map shows while it is there.
        The timer runs from the first blocked sub-step until the base moves again; turning in place in
        between does not reset it, so a base that keeps turning and bumping still fails ``blocked``.
        """
        if self._active is None:
            return
        action = self._actions[self._active]
        action.status = replace(action.status, path_length_m=action.status.path_length_m + moved_m)
        if moved_m > 0.0:
            action.blocked_since_s = None
        if bumped_at is None:
            return
        cell = self.grid.to_cell(*bumped_at)
        new_bump = lasting and self.grid.contains(*cell) and cell not in self._bumps
        if new_bump:
            self._bumps.add(cell)
        first = action.blocked_since_s is None
        if action.blocked_since_s is None:
            action.blocked_since_s = now_s
        elif now_s - action.blocked_since_s >= self.nav.blocked_timeout_s:
            self._finish(
                action,
                "failed",
                "blocked",
                f"blocked by an obstacle for {self.nav.blocked_timeout_s:.1f} s",
                now_s,
            )
            return
        if (first or new_bump) and action.status.kind == "goto" and not action.aligning:
            self._plan(action, pose, now_s)

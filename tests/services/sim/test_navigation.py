"""Costmap inflation, the planner's outcomes, path checks and the action state machine."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.common.geometry.grid import FREE, OCCUPIED, UNKNOWN, GridGeometry
from sage.services.sim.config import BaseConfig, NavigationConfig
from sage.services.sim.navigation import Navigator, PlanningError, build_costmap, path_blocked, plan_path

GRID = GridGeometry(80, 120, 0.05, 0.0, 0.0)  # 6 x 4 m
BASE, NAV = BaseConfig(), NavigationConfig()


def walled(door: bool = True) -> np.ndarray:
    """Free 6 x 4 m map with a wall at x = 3 m, with a 1 m door at y 1.5..2.5 m if asked."""
    occ = np.full(GRID.shape, FREE, dtype=np.int8)
    occ[:, 59:61] = OCCUPIED
    if door:
        occ[30:50, 59:61] = FREE
    occ[[0, -1], :] = OCCUPIED
    occ[:, [0, -1]] = OCCUPIED
    return occ


def test_costmap_is_lethal_near_obstacles_and_decays_away() -> None:
    costmap = build_costmap(walled(), GRID, BASE, NAV)
    row = costmap.cost_per_m[20]
    assert np.isinf(row[59]) and np.isinf(row[54])  # clearance 0.225 m < 0.18 m radius + 0.05 m padding
    assert np.isfinite(row[53]) and row[53] > row[49] > row[45] >= 1.0
    assert row[20] == pytest.approx(1.0)
    occ = walled()
    occ[60:70, 10:20] = UNKNOWN
    unknown = build_costmap(occ, GRID, BASE, NAV)
    assert unknown.cost_per_m[65, 15] == pytest.approx(NAV.unknown_cost)
    strict = build_costmap(occ, GRID, BASE, NavigationConfig(unknown_traversable=False))
    assert np.isinf(strict.cost_per_m[65, 15])
    with pytest.raises(ValueError, match="int8"):
        build_costmap(occ.astype(np.int16), GRID, BASE, NAV)


def test_plans_go_through_the_door() -> None:
    path = plan_path(build_costmap(walled(), GRID, BASE, NAV), (1.0, 0.8), (5.0, 0.8), 0.5)
    assert tuple(path[0]) == (1.0, 0.8) and tuple(path[-1]) == (5.0, 0.8)
    crossing = path[np.argmin(np.abs(path[:, 0] - 3.0))]
    assert 1.5 < crossing[1] < 2.5
    assert np.all(np.hypot(*np.diff(path, axis=0).T) < 0.08)  # cell to cell, then on to the exact goal


@pytest.mark.parametrize(
    ("door", "goal", "reason"),
    [
        (False, (5.0, 0.8), "no_path"),
        (True, (9.0, 1.0), "goal_outside_map"),
        (True, (3.0, 0.5), "goal_in_obstacle"),
    ],
)
def test_unreachable_goals_fail_with_a_reason(door: bool, goal: tuple[float, float], reason: str) -> None:
    with pytest.raises(PlanningError) as err:
        plan_path(build_costmap(walled(door), GRID, BASE, NAV), (1.0, 0.8), goal, 0.1)
    assert err.value.reason == reason


def test_goal_in_an_obstacle_moves_within_tolerance() -> None:
    path = plan_path(build_costmap(walled(), GRID, BASE, NAV), (1.0, 0.8), (3.0, 0.8), 0.5)
    end = path[-1]
    costmap = build_costmap(walled(), GRID, BASE, NAV)
    assert math.dist(end, (3.0, 0.8)) <= 0.5
    assert not costmap.lethal[GRID.to_cell(*end)]


def test_a_start_inside_the_lethal_zone_steps_out() -> None:
    path = plan_path(build_costmap(walled(), GRID, BASE, NAV), (2.85, 0.8), (1.0, 0.8), 0.1)
    assert tuple(path[0]) == (2.85, 0.8) and tuple(path[-1]) == (1.0, 0.8)


def test_path_blocked_matches_the_costmap() -> None:
    occ = walled()
    costmap = build_costmap(occ, GRID, BASE, NAV)
    points = np.array([[x, 1.0] for x in np.arange(0.5, 5.5, 0.05)])
    assert path_blocked(occ, GRID, points, BASE.radius_m + NAV.lethal_padding_m)
    free_points = points[points[:, 0] < 2.5]
    iy, ix = GRID.to_cells(free_points)
    assert not costmap.lethal[iy, ix].any()
    assert not path_blocked(occ, GRID, free_points, BASE.radius_m + NAV.lethal_padding_m)


class FakeMap:
    """A SLAM map the test changes by hand (bump ``scans`` when changing ``grid``)."""

    def __init__(self, grid: np.ndarray) -> None:
        self.grid, self.scans = grid, 0

    def occupancy(self) -> np.ndarray:
        return self.grid


def _drive(nav: Navigator, pose: tuple[float, float, float], seconds: float, dt: float = 0.05):
    t = 0.0
    while t < seconds and nav.active is not None:
        v, w = nav.command(pose, t, dt)
        x, y, yaw = pose
        pose = (x + v * math.cos(yaw) * dt, y + v * math.sin(yaw) * dt, yaw + w * dt)
        t += dt
        nav.on_motion(abs(v) * dt, None, t, pose)
    return pose, t


def test_navigator_reaches_the_goal_pose_and_counts_the_path() -> None:
    nav = Navigator(NAV, BASE, GRID, FakeMap(walled()))
    action = nav.goto((5.0, 0.8), math.pi / 2, 60.0, 0.0, (1.0, 0.8, 0.0))
    pose, _ = _drive(nav, (1.0, 0.8, 0.0), 60.0)
    status = nav.status(action)
    assert status.state == "succeeded", status
    assert math.dist(pose[:2], (5.0, 0.8)) <= NAV.xy_goal_tolerance_m
    assert abs(math.remainder(pose[2] - math.pi / 2, 2 * math.pi)) <= NAV.yaw_goal_tolerance_rad
    assert status.path_length_m > 4.0


def test_a_closed_door_on_the_map_triggers_a_replan_that_fails() -> None:
    fake = FakeMap(walled())
    nav = Navigator(NAV, BASE, GRID, fake)
    action = nav.goto((5.0, 0.8), None, 60.0, 0.0, (1.0, 0.8, 0.0))
    fake.grid, fake.scans = walled(door=False), 1
    nav.command((1.0, 0.8, 0.0), 0.1, 0.05)
    assert nav.status(action).state == "failed" and nav.status(action).reason == "no_path"


def test_preemption_cancel_timeout_and_spin() -> None:
    nav = Navigator(NAV, BASE, GRID, FakeMap(walled()))
    first = nav.goto((5.0, 0.8), None, 60.0, 0.0, (1.0, 0.8, 0.0))
    second = nav.spin(math.pi, 10.0, 0.5)
    assert nav.status(first).state == "canceled" and nav.status(first).reason == "preempted"
    assert nav.active == second
    _, t = _drive(nav, (1.0, 0.8, 0.0), 10.0)
    assert nav.status(second).state == "succeeded" and t == pytest.approx(
        math.pi / BASE.max_angular_speed_radps, abs=0.06
    )
    third = nav.goto((5.0, 0.8), None, 0.2, 0.0, (1.0, 0.8, 0.0))
    _drive(nav, (1.0, 0.8, 0.0), 5.0)
    assert nav.status(third).state == "timeout"
    fourth = nav.spin(1.0, 10.0, 0.0)
    assert nav.cancel(fourth, 0.1).state == "canceled"
    assert nav.cancel(fourth, 0.2).reason == "canceled"  # cancelling again changes nothing
    with pytest.raises(KeyError, match="no navigation action with id 99"):
        nav.status(99)


def test_a_bump_marks_the_map_for_later_plans_and_replans_at_once() -> None:
    fake = FakeMap(walled())
    nav = Navigator(NAV, BASE, GRID, fake)
    action = nav.goto((5.0, 2.0), None, 60.0, 0.0, (1.0, 2.0, 0.0))
    _, version = nav.costmap()
    nav.on_motion(0.0, (2.0, 2.0), 0.1, (1.8, 2.0, 0.0))
    assert nav.occupancy()[GRID.to_cell(2.0, 2.0)] == OCCUPIED
    assert fake.grid[GRID.to_cell(2.0, 2.0)] == FREE  # the SLAM map itself is untouched
    costmap, new_version = nav.costmap()
    assert new_version != version and costmap.lethal[GRID.to_cell(2.0, 2.0)]
    follower = nav._actions[action].follower
    assert follower is not None
    passing = follower.path[np.abs(follower.path[:, 0] - 2.0) < 0.1]
    assert passing.size and (np.abs(passing[:, 1] - 2.0) >= BASE.radius_m).all()  # it goes around the bump
    assert nav.status(action).state == "running"


def test_a_bump_into_another_robot_replans_but_marks_nothing() -> None:
    """Another robot moves on: the map its lidar builds shows it, the bump layer must not keep it."""
    nav = Navigator(NAV, BASE, GRID, FakeMap(walled()))
    action = nav.goto((5.0, 2.0), None, 60.0, 0.0, (1.0, 2.0, 0.0))
    planned = nav._actions[action].planned_s
    nav.on_motion(0.0, (2.0, 2.0), 0.1, (1.8, 2.0, 0.0), lasting=False)
    assert nav.occupancy()[GRID.to_cell(2.0, 2.0)] == FREE
    assert nav._actions[action].planned_s == 0.1 != planned  # replanned at once all the same
    nav.on_motion(0.0, (2.0, 2.0), 0.1 + NAV.blocked_timeout_s, (1.8, 2.0, 0.0), lasting=False)
    assert nav.status(action).reason == "blocked"  # a robot that never moves away still fails the goal

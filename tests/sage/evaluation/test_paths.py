"""The any-angle shortest path (SPL's l) against lengths worked out on paper."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scene_helpers import T, room_scene, two_rooms

from sage.common.scene import Scene
from sage.evaluation.paths import any_angle_path, segments_clear
from sage.services.sim.config import SimConfig
from sage.services.sim.ground_truth import GroundTruth

CONFIG = SimConfig()


def _truth(scene: Scene) -> GroundTruth:
    return GroundTruth(scene, CONFIG.ground_truth, CONFIG.base)


def _cell_target(gt: GroundTruth, x: float, y: float) -> tuple[np.ndarray, np.ndarray]:
    """A target mask of the one cell holding (x, y), and that cell's centre."""
    mask = np.zeros(gt.grid.shape, dtype=bool)
    iy, ix = gt.grid.to_cell(x, y)
    mask[iy, ix] = True
    return mask, np.array(gt.grid.cell_center(iy, ix))


def test_diagonal_of_an_empty_room_is_the_straight_line() -> None:
    """8 x 6 m room, (1, 1) to (7, 5): l is the Euclidean diagonal, where the 8-connected grid says
    6.6 % more (4 diagonal steps of sqrt 2 and 2 straight ones per 6 x 4 m: 7.66 m)."""
    gt = _truth(room_scene(8.0, 6.0))
    mask, goal = _cell_target(gt, 7.0, 5.0)
    path, length = any_angle_path(gt, mask, (1.0, 1.0))
    diagonal = math.hypot(goal[0] - 1.0, goal[1] - 1.0)
    assert length == pytest.approx(diagonal, rel=0.01)
    assert len(path) == 2  # one straight segment
    assert gt.geodesic_distance((1.0, 1.0), mask) > 1.05 * diagonal


def test_doorway_wraps_the_inflated_door_jamb() -> None:
    """Two 4 x 4 m rooms, a 0.9 m door at x 4, y 1.55..2.45 in a wall of thickness T. From (1, 3.6) to
    (7, 3.6) the straight line is blocked; the taut path runs to the upper jamb, whose corners
    (4 -+ T/2, 2.45) the base of radius r clears by r: tangent to the circle of radius r round the left
    corner, along its arc to the bottom, T across under the wall, the mirror image up to the goal."""
    gt = _truth(two_rooms())
    mask, goal = _cell_target(gt, 7.0, 3.6)
    start = np.array((1.0, 3.6))
    r = CONFIG.base.radius_m

    def wrap(p: np.ndarray, corner: np.ndarray) -> float:
        """Tangent from p to the circle round ``corner`` plus the arc from the tangent point down to
        the circle's lowest point."""
        d = float(np.hypot(*(p - corner)))
        bearing = abs(math.atan2(p[1] - corner[1], p[0] - corner[0]))  # from the corner, 0..pi
        tangent_angle = bearing + math.acos(r / d)  # measured the same way round, toward the bottom
        return math.sqrt(d * d - r * r) + r * (1.5 * math.pi - tangent_angle)

    exact = (
        wrap(start, np.array((4 - T / 2, 2.45)))
        + T
        + wrap(goal * [-1, 1] + [8, 0], np.array((4 - T / 2, 2.45)))
    )
    path, length = any_angle_path(gt, mask, (1.0, 3.6))
    assert length == pytest.approx(exact, rel=0.01)
    assert length >= math.hypot(*(goal - start))  # never shorter than the straight line
    assert length < gt.geodesic_distance((1.0, 3.6), mask)
    assert min(y for _, y in path) < 2.45 - r + 0.05  # it went through the door, under the jamb
    clear = [
        segments_clear(gt.navigable, gt.grid, np.array(a), np.array([b]))[0]
        for a, b in itertools.pairwise(path)
    ]
    assert all(clear)


def test_no_door_no_path_and_a_start_inside_the_target() -> None:
    gt = _truth(two_rooms(door=False))
    mask, _ = _cell_target(gt, 7.0, 2.0)
    assert any_angle_path(gt, mask, (1.0, 2.0)) == ([], math.inf)
    path, length = any_angle_path(gt, mask, (7.0, 2.0))
    assert (path, length) == ([(7.0, 2.0)], 0.0)


def test_segments_through_a_wall_are_blocked() -> None:
    gt = _truth(two_rooms(door=False))
    ends = np.array([[3.0, 2.0], [7.0, 2.0]])
    assert segments_clear(gt.navigable, gt.grid, np.array([1.0, 2.0]), ends).tolist() == [True, False]

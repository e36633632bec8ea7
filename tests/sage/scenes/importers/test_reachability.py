"""Reachability in the import report: a geodesic path on the navigation grid, not a straight line."""

from __future__ import annotations

import math

import pytest
from scene_helpers import box, walls_around

from sage.common.scene import Room, Scene, Wall
from sage.scenes.importers.config import ImportConfig
from sage.scenes.importers.report import reachable_objects

T = 0.1


def closet_scene(door: bool) -> Scene:
    """A 6 x 4 m room with a 2 x 2 m closet in its lower right corner (x 4..6, y 0..2), shut or with a
    0.9 m door in its top wall at x 4.6..5.5; a box just inside the closet's left wall (x 4.15..4.55)
    and a box in the open room."""
    room = Room(id=1, room_type="living room", polygon_xy=[(0, 0), (6, 0), (6, 4), (0, 4)])
    top = [Wall(start_xy=(4.0 - T / 2, 2.0), end_xy=(6.0 + T / 2, 2.0), thickness_m=T)]
    if door:
        top = [
            Wall(start_xy=(4.0 - T / 2, 2.0), end_xy=(4.6, 2.0), thickness_m=T),
            Wall(start_xy=(5.5, 2.0), end_xy=(6.0 + T / 2, 2.0), thickness_m=T),
        ]
    walls = [*walls_around(0, 0, 6, 4), Wall(start_xy=(4.0, -T / 2), end_xy=(4.0, 2.0), thickness_m=T), *top]
    objects = [box(1, 4.35, 1.0, (0.4, 0.4, 0.8)), box(2, 1.5, 2.0, (0.5, 0.5, 0.8))]
    return Scene(name="closet", rooms=[room], walls=walls, objects=objects)


def test_an_object_behind_a_thin_wall_is_not_reachable_through_it() -> None:
    # straight across the closet wall the box is 0.4 m from the open room's navigable cells
    # (x < 4 - 0.05 - 0.18): well within 1 m, but no path leads round the shut closet
    reach, _ = reachable_objects(closet_scene(door=False), {}, ImportConfig())
    assert reach[1] == math.inf
    assert reach[2] == pytest.approx(0.18, abs=0.06)


def test_through_a_door_the_path_length_decides() -> None:
    # with a door, the base gets into the closet; the box is then reachable along the path
    reach, _ = reachable_objects(closet_scene(door=True), {}, ImportConfig())
    assert reach[1] <= ImportConfig().reach_distance_m

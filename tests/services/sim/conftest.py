"""Small hand-built scenes whose geometry the tests can reason about exactly."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import pytest
from scene_helpers import T, box, walls_around

from sage.services.sim.scene import Door, Room, Scene, SceneObject, Wall

SceneFactory = Callable[..., Scene]


@pytest.fixture
def room_scene() -> SceneFactory:
    """One rectangular room from (0, 0) to (width, height) with walls, holding the given objects."""

    def build(width: float = 6.0, height: float = 4.0, objects: Sequence[SceneObject] = ()) -> Scene:
        room = Room(
            id=1, room_type="living room", polygon_xy=[(0, 0), (width, 0), (width, height), (0, height)]
        )
        return Scene(
            name="room", rooms=[room], walls=walls_around(0, 0, width, height), objects=list(objects)
        )

    return build


@pytest.fixture
def two_rooms() -> SceneFactory:
    """Two 4 x 4 m rooms side by side (x 0..4 and 4..8); the wall between has a 0.9 m door or none."""

    def build(door: bool = True, objects: Sequence[SceneObject] = ()) -> Scene:
        rooms = [
            Room(id=1, room_type="bedroom", polygon_xy=[(0, 0), (4, 0), (4, 4), (0, 4)]),
            Room(id=2, room_type="office", polygon_xy=[(4, 0), (8, 0), (8, 4), (4, 4)]),
        ]
        walls = walls_around(0, 0, 8, 4)
        doors = []
        if door:
            walls += [
                Wall(start_xy=(4, -T / 2), end_xy=(4, 1.55), thickness_m=T),
                Wall(start_xy=(4, 2.45), end_xy=(4, 4 + T / 2), thickness_m=T),
            ]
            doors.append(Door(center_xy=(4.0, 2.0), width_m=0.9, axis="y", room_ids=(1, 2)))
        else:
            walls.append(Wall(start_xy=(4, -T / 2), end_xy=(4, 4 + T / 2), thickness_m=T))
        return Scene(name="two-rooms", rooms=rooms, walls=walls, doors=doors, objects=list(objects))

    return build


@pytest.fixture
def make_box() -> Callable[..., SceneObject]:
    """The :func:`box` helper, for tests (conftest modules cannot be imported by name)."""
    return box

"""Scene pieces shared by the hand-built test scenes (importable from any test: ``pythonpath`` in pyproject)."""

from __future__ import annotations

from collections.abc import Sequence

from sage.common.scene import Door, ObjectPose, Part, Room, Scene, SceneObject, Wall

T = 0.1  # wall thickness


def walls_around(x0: float, y0: float, x1: float, y1: float) -> list[Wall]:
    """Four walls of thickness ``T`` centred on the rectangle's edges, overlapping at the corners."""
    h = T / 2
    return [
        Wall(start_xy=(x0 - h, y0), end_xy=(x1 + h, y0), thickness_m=T),
        Wall(start_xy=(x0 - h, y1), end_xy=(x1 + h, y1), thickness_m=T),
        Wall(start_xy=(x0, y0 - h), end_xy=(x0, y1 + h), thickness_m=T),
        Wall(start_xy=(x1, y0 - h), end_xy=(x1, y1 + h), thickness_m=T),
    ]


def box(
    object_id: int,
    x: float,
    y: float,
    size: tuple[float, float, float],
    category: str = "cabinet",
    yaw: float = 0.0,
    z: float = 0.0,
    color_name: str = "red",
    color_rgb: tuple[float, float, float] = (0.8, 0.1, 0.1),
) -> SceneObject:
    """A one-part box object standing at (x, y)."""
    return SceneObject(
        id=object_id,
        category=category,
        color_name=color_name,
        color_rgb=color_rgb,
        pose=ObjectPose(x_m=x, y_m=y, z_m=z, yaw_rad=yaw),
        parts=[Part(shape="box", size_m=size)],
    )


def room_scene(width: float = 6.0, height: float = 4.0, objects: Sequence[SceneObject] = ()) -> Scene:
    """One rectangular room from (0, 0) to (width, height) with walls, holding the given objects."""
    room = Room(id=1, room_type="living room", polygon_xy=[(0, 0), (width, 0), (width, height), (0, height)])
    return Scene(name="room", rooms=[room], walls=walls_around(0, 0, width, height), objects=list(objects))


def two_rooms(door: bool = True, objects: Sequence[SceneObject] = ()) -> Scene:
    """Two 4 x 4 m rooms side by side (x 0..4 and 4..8); the wall between has a 0.9 m door or none."""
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

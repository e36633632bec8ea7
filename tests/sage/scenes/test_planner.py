"""Floor plans on their own: rooms tile the footprint, doors connect every room, walls leave door gaps."""

from __future__ import annotations

import numpy as np
import pytest

from sage.scenes.config import GeneratorConfig
from sage.scenes.planner import FloorPlanner, Layout, door_records, room_records, wall_records

CONFIG = GeneratorConfig()


def _plans(kind: str, rooms: int, count: int = 12) -> list[Layout]:
    """Up to ``count`` layouts of one kind drawn from consecutive seeds (a draw may find no plan)."""
    plans = []
    for seed in range(3 * count):
        planner = FloorPlanner(np.random.default_rng(seed), CONFIG)
        layout = (
            planner.corridor(rooms, 16.0 * rooms)
            if kind == "corridor"
            else planner.partition(rooms, 16.0 * rooms)
        )
        if layout is not None:
            plans.append(layout)
    return plans[:count]


def _connected(layout: Layout) -> bool:
    reached, todo = {0}, [0]
    while todo:
        room = todo.pop()
        for a, b in layout.doors:
            for here, there in ((a, b), (b, a)):
                if here == room and there not in reached:
                    reached.add(there)
                    todo.append(there)
    return len(reached) == len(layout.rects)


@pytest.mark.parametrize("kind", ["corridor", "partition"])
def test_every_room_can_be_reached_through_doors(kind: str) -> None:
    plans = _plans(kind, rooms=5)
    assert plans, f"no {kind} plan drawn"
    for layout in plans:
        assert len(layout.rects) == len(layout.types) == 5
        assert _connected(layout)
        assert all(
            "bathroom" not in (layout.types[a], layout.types[b])
            for a, b in layout.doors[len(layout.rects) - 1 :]
        )


def test_corridor_rooms_open_onto_the_hallway() -> None:
    for layout in _plans("corridor", rooms=6):
        assert layout.types[0] == "hallway"
        assert {(0, i) for i in range(1, len(layout.rects))} <= set(layout.doors)


def test_partition_rooms_tile_the_footprint() -> None:
    for layout in _plans("partition", rooms=4):
        x1 = max(r.x1 for r in layout.rects)
        y1 = max(r.y1 for r in layout.rects)
        assert sum(r.area for r in layout.rects) == pytest.approx(x1 * y1)


def test_walls_leave_a_gap_at_every_door() -> None:
    rng = np.random.default_rng(0)
    for layout in _plans("partition", rooms=5):
        doors = door_records(layout, rng, CONFIG)
        walls = wall_records(layout.rects, doors, CONFIG)
        for door in doors:
            line, along = (1, 0) if door.axis == "x" else (0, 1)
            same_line = [w for w in walls if w.start_xy[line] == w.end_xy[line] == door.center_xy[line]]
            spans = [sorted((w.start_xy[along], w.end_xy[along])) for w in same_line]
            assert spans, f"no wall on the line of the door at {door.center_xy}"
            assert not any(lo < door.center_xy[along] < hi for lo, hi in spans), door
        rooms = room_records(layout, rng)
        assert [room.id for room in rooms] == list(range(1, len(layout.rects) + 1))

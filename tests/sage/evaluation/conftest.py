"""Hand-built scenes whose shortest paths can be worked out on paper, and result records to aggregate."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from scene_helpers import T, box, walls_around

from sage.common.scene import Door, Room, Scene, SceneObject, Wall
from sage.services.sim.config import SimConfig
from sage.services.sim.core import SimCore


def bed_at(x: float, y: float, object_id: int = 1) -> SceneObject:
    """A 1 x 1 x 0.6 m box labelled "bed", footprint x-0.5..x+0.5, y-0.5..y+0.5."""
    return box(object_id, x, y, (1.0, 1.0, 0.6), category="bed")


def corridor_scene() -> Scene:
    """One 8 x 4 m room; a bed whose footprint spans x 6..7, y 1.5..2.5; a chair in a corner; a 0.4 m
    high trash can by the lower wall, below the camera's view from closer than about 0.65 m.

    From (1, 2) the nearest cell within 1.0 m of the bed lies at x = 5.0 on the line y = 2, so the
    shortest path is 4.0 m (to the grid's resolution).
    """
    chair = box(2, 1.0, 3.5, (0.4, 0.4, 0.9), "chair", color_name="blue", color_rgb=(0.1, 0.1, 0.8))
    trash = box(3, 3.5, 0.6, (0.2, 0.2, 0.4), "trash can", color_name="grey", color_rgb=(0.5, 0.5, 0.5))
    room = Room(id=1, room_type="bedroom", polygon_xy=[(0, 0), (8, 0), (8, 4), (0, 4)])
    objects = [bed_at(6.5, 2.0), chair, trash]
    return Scene(name="corridor", rooms=[room], walls=walls_around(0, 0, 8, 4), objects=objects)


def walled_scene(second_bed: bool = False) -> Scene:
    """Two 4 x 4 m rooms (x 0..4 and 4..8) joined by a 0.9 m door at y 0.5..1.4; a bed against the
    dividing wall in the right room (footprint x 4.15..5.15, y 2.9..3.9); with ``second_bed`` another
    one in the far corner of the left room (x 0.2..1.2, y 0.1..1.1)."""
    rooms = [
        Room(id=1, room_type="bedroom", polygon_xy=[(0, 0), (4, 0), (4, 4), (0, 4)]),
        Room(id=2, room_type="office", polygon_xy=[(4, 0), (8, 0), (8, 4), (4, 4)]),
    ]
    walls = [
        *walls_around(0, 0, 8, 4),
        Wall(start_xy=(4, -T / 2), end_xy=(4, 0.5), thickness_m=T),
        Wall(start_xy=(4, 1.4), end_xy=(4, 4 + T / 2), thickness_m=T),
    ]
    doors = [Door(center_xy=(4.0, 0.95), width_m=0.9, axis="y", room_ids=(1, 2))]
    beds = [bed_at(4.65, 3.4), bed_at(0.7, 0.6, object_id=2)] if second_bed else [bed_at(4.65, 3.4)]
    return Scene(name="walled", rooms=rooms, walls=walls, doors=doors, objects=beds)


def _corridor_sim() -> SimCore:
    return SimCore(corridor_scene(), SimConfig(start_pose=(1.0, 2.0, 0.0), raycast_threads=1), seed=0)


def _walled_sim() -> SimCore:
    return SimCore(walled_scene(), SimConfig(start_pose=(1.0, 3.4, 0.0), raycast_threads=1), seed=0)


@pytest.fixture(scope="module")
def corridor_sim() -> SimCore:
    """Shared by tests that only look (judging renders but does not move the robot)."""
    return _corridor_sim()


@pytest.fixture(scope="module")
def walled_sim() -> SimCore:
    return _walled_sim()


@pytest.fixture
def fresh_corridor_sim() -> SimCore:
    """A sim of its own, for tests that drive the robot."""
    return _corridor_sim()


@pytest.fixture
def fresh_walled_sim() -> SimCore:
    return _walled_sim()


COMMIT_RULE = {"soft_threshold": 0.6, "hard_threshold": 0.8, "sustained_s": 1.0, "max_gap_s": 1.0}
"""The coordinator's defaults (DESIGN.md section 6), as a run records them with each query."""


def make_record(
    episode: str, query: int, success: bool, spl: float, failure_mode: str | None = None, **extra: Any
) -> dict[str, Any]:
    """A result record with the fields the metrics read (arm and seeds taken from the episode id)."""
    arm, scene, start = episode.split("/")
    record = {
        "arm": arm,
        "scene_seed": int(scene),
        "start_index": int(start),
        "query_index": query,
        "episode": episode,
        "category": "bed",
        "success": success,
        "spl": spl,
        "success_thesis": extra.pop("success_thesis", success),
        "spl_thesis": extra.pop("spl_thesis", spl),
        "failure_mode": None if success else (failure_mode or "did_not_see_goal"),
        "path_length_m": 10.0,
        "sim_time_s": 30.0,
        "target_seen": extra.pop("target_seen", success),
        "tracks": extra.pop("tracks", []),
        "commit_rule": extra.pop("commit_rule", COMMIT_RULE),
    }
    record.update(extra)
    return record


@pytest.fixture
def record() -> Callable[..., dict[str, Any]]:
    """The :func:`make_record` helper (conftest modules cannot be imported by name)."""
    return make_record

"""Changing homes: seeded moves, removals and additions, with ground truth and both renderers following."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scene_helpers import box, room_scene

from sage.scenes.generator import generate_scene
from sage.services.sim.config import SimConfig
from sage.services.sim.core import SimCore
from sage.services.sim.home_changes import HomeChangeConfig, apply_home_changes, change_home

CHAIR, TABLE, SOFA = 1, 2, 3


def _room_sim(renderer: str = "raycast", start: tuple[float, float, float] = (4.0, 2.5, 0.0)) -> SimCore:
    scene = room_scene(
        8.0,
        6.0,
        [
            box(CHAIR, 1.5, 1.5, (0.5, 0.5, 0.9), "chair"),
            box(TABLE, 4.0, 4.5, (1.2, 0.8, 0.75), "table"),
            box(SOFA, 6.5, 1.5, (1.8, 0.8, 0.8), "sofa"),
        ],
    )
    return SimCore(scene, SimConfig(renderer=renderer, start_pose=start), seed=0)  # type: ignore[arg-type]


def _pixels_of(sim: SimCore, object_id: int, look_at: tuple[float, float]) -> int:
    """Pixels of ``object_id`` in a view from the middle of the room toward ``look_at``."""
    x, y, _ = sim.base_pose()
    yaw = math.atan2(look_at[1] - y, look_at[0] - x)
    return sim.visible_pixels([object_id], (x, y, yaw)).get(object_id, 0)


def test_changes_are_seeded_and_independent_of_the_robot() -> None:
    scene = generate_scene(0)
    config = HomeChangeConfig(moves=2, removals=1, additions=1)
    sim = SimCore(scene, SimConfig(), seed=0)

    def draw(seed: int) -> list[dict[str, object]]:
        _, changes = change_home(
            scene, config, sim.config.ground_truth, sim.config.base, np.random.default_rng(seed)
        )
        return [c.to_json() for c in changes]

    assert draw(3) == draw(3)
    assert draw(3) != draw(4)
    assert [c["kind"] for c in draw(3)] == ["remove", "move", "move", "add"]


@pytest.mark.parametrize("renderer", ["raycast", "raster"])
def test_a_moved_object_is_rendered_and_judged_where_it_now_stands(renderer: str) -> None:
    sim = _room_sim(renderer)
    old = sim.ground_truth.instances[CHAIR].centroid_xyz[:2]
    assert _pixels_of(sim, CHAIR, old) > 500
    config = HomeChangeConfig(moves=1, min_shift_m=2.5)
    (change,) = apply_home_changes(sim, config, np.random.default_rng(1), focus={"chair"})
    assert (change.kind, change.object_id, change.applied) == ("move", CHAIR, True)
    assert change.after_xy is not None and math.dist(change.after_xy, old) >= 2.5
    new = sim.ground_truth.instances[CHAIR].centroid_xyz[:2]
    assert math.dist(new, change.after_xy) < 0.05
    assert _pixels_of(sim, CHAIR, old) == 0, "nothing is left where the chair stood"
    assert _pixels_of(sim, CHAIR, new) > 500, "the chair is seen where it stands now"
    assert sim.ground_truth.success_mask([CHAIR]).any()
    footprint = sim.ground_truth.footprint_mask([CHAIR])
    iy, ix = sim.ground_truth.grid.to_cell(*new)
    assert footprint[iy, ix] and sim.ground_truth.obstacles[iy, ix], "the base now bumps into it there"


def test_removal_spares_the_last_instance_of_a_kept_category_and_addition_copies() -> None:
    sim = _room_sim(start=(7.4, 5.4, math.pi))  # in a corner, out of the way
    config = HomeChangeConfig(removals=2, additions=1)
    changes = apply_home_changes(sim, config, np.random.default_rng(0), keep={"chair", "table"})
    removed = [c for c in changes if c.kind == "remove"]
    assert [c.category for c in removed] == ["sofa"], "only the sofa may go; the second removal has nothing"
    assert SOFA not in sim.ground_truth.instances and not sim.ground_truth.instances_of("sofa")
    (added,) = [c for c in changes if c.kind == "add"]
    assert added.applied and added.object_id == 4
    copy = sim.ground_truth.instances[4]
    assert copy.category in {"chair", "table"}
    assert _pixels_of(sim, 4, copy.centroid_xyz[:2]) > 0


def test_every_object_stays_reachable_and_off_the_robot() -> None:
    scene = generate_scene(1)
    sim = SimCore(scene, SimConfig(), seed=0)
    rng = np.random.default_rng(0)
    for _ in range(3):
        apply_home_changes(sim, HomeChangeConfig(moves=3, additions=1), rng)
        assert not sim.ground_truth.collides(*sim.base_pose()[:2])
        for instance in sim.ground_truth.instances.values():
            assert sim.ground_truth.success_mask([instance.id]).any(), instance


def test_no_placement_is_made_next_to_the_robot() -> None:
    sim = _room_sim()
    x, y, _ = sim.base_pose()
    rng = np.random.default_rng(0)
    undone = 0
    for _ in range(10):
        for change in apply_home_changes(sim, HomeChangeConfig(moves=2, additions=2), rng):
            assert change.after_xy is not None or not change.applied
            if change.after_xy is not None:
                near = math.dist(change.after_xy, (x, y)) < sim.config.base.radius_m + 0.5
                assert not (near and change.applied)
                undone += not change.applied  # drawn next to the robot
                where = sim.ground_truth.instances.get(change.object_id)
                moved_there = where is not None and math.dist(where.centroid_xyz[:2], change.after_xy) < 0.05
                assert moved_there == change.applied
        assert not sim.ground_truth.collides(x, y)
    assert undone, "in a small room some placements are drawn next to the robot"


def test_a_changed_scene_must_keep_the_building_and_the_robot_free() -> None:
    sim = _room_sim()
    with pytest.raises(ValueError, match="keeps the rooms, walls and doors"):
        sim.change_scene(room_scene(9.0, 6.0, sim.scene.objects))
    x, y, _ = sim.base_pose()
    on_robot = sim.scene.model_copy(update={"objects": [*sim.scene.objects, box(9, x, y, (0.6, 0.6, 0.8))]})
    with pytest.raises(ValueError, match="puts an object on the robot"):
        sim.change_scene(on_robot)
    assert 9 not in sim.ground_truth.instances

"""Generated homes: valid, deterministic by seed, navigable, every object reachable."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from sage.common.scene import Scene
from sage.evaluation.config import SPLITS
from sage.scenes.categories import CATEGORIES, KITCHENETTE, ROOM_PRIORS
from sage.scenes.config import GeneratorConfig
from sage.scenes.generator import generate_scene
from sage.services.sim.config import BaseConfig, GroundTruthConfig
from sage.services.sim.geometry import rasterize, scene_solids
from sage.services.sim.ground_truth import GroundTruth
from sage.services.sim.navgrid import components

SEEDS = tuple(range(10))


@cache
def scene_of(seed: int) -> Scene:
    return generate_scene(seed)


@cache
def truth_of(seed: int) -> GroundTruth:
    return GroundTruth(scene_of(seed), GroundTruthConfig(), BaseConfig())


@pytest.mark.parametrize("seed", SEEDS)
def test_homes_have_the_promised_size_and_rooms(seed: int) -> None:
    scene = scene_of(seed)
    assert 40.0 <= scene.area_m2 <= 200.0
    assert 3 <= len(scene.rooms) <= 8
    assert scene.kind in ("house", "apartment")
    assert scene.walls and scene.doors
    assert {"living room", "bathroom", "bedroom"} <= {r.room_type for r in scene.rooms}
    assert len(scene.objects) >= 10
    assert [o.id for o in scene.objects] == list(range(1, len(scene.objects) + 1))
    assert Scene.model_validate_json(scene.model_dump_json()) == scene


@pytest.mark.parametrize("seed", SEEDS)
def test_free_space_is_connected_and_every_object_is_reachable(seed: int) -> None:
    gt = truth_of(seed)
    assert components(gt.navigable)[1] == 1
    for instance in gt.instances.values():
        assert gt.success_mask([instance.id]).any(), f"{instance.category} {instance.id} is not reachable"
    # and reachable means a finite geodesic distance from anywhere navigable
    some_object = next(iter(gt.instances.values()))
    field = gt.distance_field(gt.success_mask([some_object.id]))
    assert np.isfinite(field[gt.navigable]).all()


@pytest.mark.parametrize("seed", SEEDS[:4])
def test_the_lidar_plane_sees_every_obstacle_the_base_can_hit(seed: int) -> None:
    gt = truth_of(seed)
    lidar = rasterize(gt.grid, scene_solids(scene_of(seed)), 0.25, 0.25)
    assert not (gt.obstacles & ~lidar).any()


def test_objects_follow_their_room_priors() -> None:
    for seed in SEEDS:
        gt = truth_of(seed)
        has_kitchen = any(r.room_type == "kitchen" for r in scene_of(seed).rooms)
        for room in scene_of(seed).rooms:
            allowed = {rule.category for rule in ROOM_PRIORS[room.room_type]}
            if room.room_type == "living room" and not has_kitchen:
                allowed |= {rule.category for rule in KITCHENETTE}
            present = {i.category for i in gt.instances.values() if i.room_id == room.id}
            assert present <= allowed, (seed, room.room_type, present - allowed)
        for instance in gt.instances.values():
            if instance.category in {"toilet", "bathtub", "shower"}:
                assert instance.room_type == "bathroom"
            if instance.category == "bed":
                assert instance.room_type == "bedroom"


def test_at_least_25_categories_across_seeds() -> None:
    seen = set().union(*(scene_of(s).categories() for s in SEEDS))
    assert len(seen) >= 25, sorted(seen)
    assert seen <= set(CATEGORIES)


def test_several_instances_where_natural() -> None:
    counts = [sum(o.category == "chair" for o in scene_of(s).objects) for s in SEEDS]
    assert max(counts) >= 4


def test_same_seed_same_scene_other_seed_other_scene() -> None:
    assert generate_scene(3).model_dump_json() == scene_of(3).model_dump_json()
    assert generate_scene(4).model_dump_json() != scene_of(3).model_dump_json()


def test_room_count_can_be_asked_for() -> None:
    for n in (3, 5, 8):
        scene = generate_scene(11, num_rooms=n)
        assert len(scene.rooms) == n
        assert 40.0 <= scene.area_m2 <= 200.0
    with pytest.raises(ValueError, match=r"num_rooms must lie in \[3, 8\], got 9"):
        generate_scene(1, num_rooms=9)


def test_generator_config_is_checked() -> None:
    with pytest.raises(ValueError, match="min_rooms 6 exceeds max_rooms 4"):
        GeneratorConfig(min_rooms=6, max_rooms=4)
    with pytest.raises(ValueError, match="hallway_width_range_m"):
        GeneratorConfig(hallway_width_range_m=(1.0, 1.5))


def test_every_scene_of_the_evaluation_splits_generates() -> None:
    """Scene 2036 once stopped E1 at planning: a hallway band exactly two rooms deep left a rounding
    error between the bounds of a uniform draw."""
    for seed in (*SPLITS["dev"], *SPLITS["test"], *range(5000, 5020)):
        assert generate_scene(seed).objects, seed

"""The category table: enough HM3D-like categories, sane sizes, shapes the lidar can see."""

from __future__ import annotations

import pytest

from sage.common.geometry.grid import GridGeometry
from sage.common.scene import ObjectPose, SceneObject
from sage.scenes.categories import CATEGORIES, COLORS, KITCHENETTE, ROOM_PRIORS
from sage.services.sim.geometry import part_solid, rasterize

PLACED_ON_OR_HUNG = {
    r.category for rules in ROOM_PRIORS.values() for r in rules if r.placement in ("on", "wall_mounted")
}
GENERATED = {r.category for rules in (*ROOM_PRIORS.values(), KITCHENETTE) for r in rules}
"""What the generator places; the other categories are for imported scenes and their labels."""


def test_at_least_25_categories_including_hm3d_objectnav_ones() -> None:
    assert len(CATEGORIES) >= 25
    assert {
        "bed",
        "toilet",
        "chair",
        "sofa",
        "tv",
        "plant",
        "table",
        "sink",
        "refrigerator",
        "oven",
        "bathtub",
        "cabinet",
        "shelf",
    } <= set(CATEGORIES)


def test_sizes_and_colours_are_plausible() -> None:
    for cat in CATEGORIES.values():
        for lo, hi in cat.size_range_m:
            assert 0.0 < lo <= hi <= 2.5, cat.name
        assert cat.colors and set(cat.colors) <= set(COLORS), cat.name
        if cat.round:
            assert cat.size_range_m[0] == cat.size_range_m[1], cat.name


def test_room_priors_name_known_categories_and_anchors() -> None:
    for rules in ROOM_PRIORS.values():
        names = [r.category for r in rules]
        for i, rule in enumerate(rules):
            assert rule.category in CATEGORIES
            assert 0.0 < rule.probability <= 1.0 and 1 <= rule.count[0] <= rule.count[1]
            if rule.anchor is not None:
                assert rule.anchor in names[:i], (
                    f"{rule.category} anchors on {rule.anchor} placed later or never"
                )


@pytest.mark.parametrize("name", sorted(GENERATED - PLACED_ON_OR_HUNG))
@pytest.mark.parametrize("corner", [0, 1])
def test_what_the_base_can_hit_the_lidar_plane_crosses(name: str, corner: int) -> None:
    """Parts below the body height of generated objects stay within the footprint of parts crossing
    the 0.25 m scan plane (imported objects have their own geometry)."""
    cat = CATEGORIES[name]
    w, d, h = (rng[corner] for rng in cat.size_range_m)
    d = w if cat.round else d
    obj = SceneObject(
        id=1,
        category=name,
        color_rgb=(0.5, 0.5, 0.5),
        pose=ObjectPose(x_m=0.0, y_m=0.0),
        parts=cat.build(w, d, h),
    )
    solids = [part_solid(obj, p, {}) for p in obj.parts]
    grid = GridGeometry.covering((-1.5, -1.5), (1.5, 1.5), 0.01, 0.0)
    body = rasterize(grid, solids, 0.0, 1.0)
    plane = rasterize(grid, solids, 0.25, 0.25)
    assert body.any()
    assert not (body & ~plane).any()


def test_hung_categories_hang_above_the_body() -> None:
    for name in ("picture", "mirror"):
        mount = CATEGORIES[name].mount_height_range_m
        assert mount is not None and mount[0] > 1.0


def test_furnished_home_categories_are_for_imports_and_labels_only() -> None:
    """Growing the list must not change generated homes: the generator places none of the new ones."""
    imported_only = {"rug", "curtain", "ceiling light", "shoe rack", "rack", "vase", "clock", "kettle"}
    assert imported_only <= set(CATEGORIES)
    assert not imported_only & GENERATED

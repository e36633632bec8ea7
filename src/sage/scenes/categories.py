"""Object categories (close to HM3D's), their sizes, colours and shapes, and where rooms put them.

Sizes are ranges of typical furniture in metres (width along the object's x, depth along its y, height);
the part templates build a recognisable silhouette from boxes and cylinders. Every template keeps the
parts that reach into the robot's body height inside the footprint of the parts that cross the
lidar plane (0.1 to 0.8 m), so the 2D lidar sees every obstacle the base can hit; parts above the
body (lamp shades, plant crowns) may overhang.

Room priors (:data:`ROOM_PRIORS`) say which categories a room type holds, how many, how likely, and
how they are placed: against a wall, in a corner, in the middle, beside, around, in front of or on
top of an anchor object, opposite an anchor across the room, or hung on a wall.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from sage.common.scene import Part, RoomType, Vec3

Range = tuple[float, float]
Placement = Literal[
    "wall", "corner", "center", "beside", "around", "front_of", "on", "opposite", "wall_mounted"
]

COLORS: dict[str, Vec3] = {
    "white": (0.92, 0.92, 0.9),
    "black": (0.1, 0.1, 0.11),
    "grey": (0.5, 0.5, 0.52),
    "silver": (0.75, 0.76, 0.78),
    "brown": (0.45, 0.29, 0.16),
    "light brown": (0.7, 0.53, 0.34),
    "beige": (0.86, 0.78, 0.62),
    "red": (0.75, 0.13, 0.12),
    "blue": (0.16, 0.3, 0.7),
    "green": (0.2, 0.55, 0.22),
    "yellow": (0.9, 0.78, 0.2),
    "orange": (0.9, 0.5, 0.15),
    "pink": (0.9, 0.55, 0.65),
}

WOOD: Vec3 = COLORS["light brown"]
DARK: Vec3 = (0.15, 0.15, 0.16)
PORCELAIN: Vec3 = COLORS["white"]
LEAVES: Vec3 = (0.18, 0.5, 0.2)

PartBuilder = Callable[[float, float, float], list[Part]]


@dataclass(frozen=True)
class Category:
    """One object category: size ranges, colour names, shape template, wall-mount height if hung.

    A ``round`` category stands on a cylinder, so its depth is drawn equal to its width.
    """

    name: str
    size_range_m: tuple[Range, Range, Range]
    colors: tuple[str, ...]
    build: PartBuilder
    mount_height_range_m: Range | None = None
    round: bool = False


def _box(
    w: float, d: float, h: float, x: float = 0.0, y: float = 0.0, z: float = 0.0, color: Vec3 | None = None
) -> Part:
    return Part(shape="box", size_m=(w, d, h), offset_m=(x, y, z), color_rgb=color)


def _cyl(
    diameter: float, h: float, x: float = 0.0, y: float = 0.0, z: float = 0.0, color: Vec3 | None = None
) -> Part:
    return Part(shape="cylinder", size_m=(diameter, diameter, h), offset_m=(x, y, z), color_rgb=color)


def _single_box(w: float, d: float, h: float) -> list[Part]:
    return [_box(w, d, h)]


def _bed(w: float, d: float, h: float) -> list[Part]:
    frame_h = h - 0.2
    return [
        _box(w, d, frame_h, color=WOOD),
        _box(w - 0.04, d - 0.12, 0.2, y=0.04, z=frame_h),
        _box(w, 0.08, 1.0, y=-d / 2 + 0.04, color=WOOD),
    ]


def _topped(top_color: Vec3, top_m: float) -> PartBuilder:
    """A cabinet-like body with a top slab of another colour (counter, desk, sink, oven, table)."""

    def build(w: float, d: float, h: float) -> list[Part]:
        return [_box(w, d, h - top_m), _box(w, d, top_m, z=h - top_m, color=top_color)]

    return build


def _sink(w: float, d: float, h: float) -> list[Part]:
    return [
        _box(w, d, h - 0.05),
        _box(w, d, 0.05, z=h - 0.05, color=PORCELAIN),
        _cyl(0.06, 0.25, y=-d / 2 + 0.08, z=h, color=COLORS["silver"]),
    ]


def _toilet(w: float, d: float, h: float) -> list[Part]:
    tank_d = 0.2
    bowl = min(w, d - tank_d)
    return [
        _box(w, tank_d, h, y=-d / 2 + tank_d / 2),
        _cyl(bowl, 0.42, y=d / 2 - bowl / 2),
    ]


def _shower(w: float, d: float, h: float) -> list[Part]:
    return [_box(w, d, 0.12, color=PORCELAIN), _box(w, d, h - 0.12, z=0.12)]


def _chair(w: float, d: float, h: float) -> list[Part]:
    seat_h = 0.46
    return [_box(w, d, seat_h), _box(w, 0.07, h - seat_h, y=-d / 2 + 0.035, z=seat_h)]


def _sofa(w: float, d: float, h: float) -> list[Part]:
    base_h, back_d, arm_w = 0.42, 0.22, min(0.18, w / 5)
    return [
        _box(w, d, base_h),
        _box(w, back_d, h - base_h, y=-d / 2 + back_d / 2, z=base_h),
        _box(arm_w, d - back_d, 0.2, x=-w / 2 + arm_w / 2, y=back_d / 2, z=base_h),
        _box(arm_w, d - back_d, 0.2, x=w / 2 - arm_w / 2, y=back_d / 2, z=base_h),
    ]


def _tv(w: float, d: float, h: float) -> list[Part]:
    return [_box(0.3, d, 0.06, color=DARK), _box(w, d, h - 0.06, z=0.06)]


def _plant(w: float, d: float, h: float) -> list[Part]:
    pot_h, crown_z = 0.4, 1.05
    parts = [_cyl(w, pot_h), _cyl(w, min(h, crown_z) - pot_h, z=pot_h, color=LEAVES)]
    if h > crown_z + 0.05:
        parts.append(_cyl(w * 1.6, h - crown_z, z=crown_z, color=LEAVES))
    return parts


def _lamp(w: float, d: float, h: float) -> list[Part]:
    base = w * 0.75
    return [
        _cyl(base, 0.3, color=DARK),
        _cyl(0.04, h - 0.3, z=0.3, color=DARK),
        _cyl(w, 0.35, z=h - 0.35),
    ]


def _coat_rack(w: float, d: float, h: float) -> list[Part]:
    return [_cyl(w, 0.3), _cyl(0.05, h - 0.45, z=0.3), _cyl(w, 0.15, z=h - 0.15)]


def _laptop(w: float, d: float, h: float) -> list[Part]:
    return [_box(w, d, 0.02), _box(w, 0.015, h - 0.02, y=-d / 2 + 0.0075, z=0.02, color=DARK)]


def _cylinder(w: float, d: float, h: float) -> list[Part]:
    return [_cyl(w, h)]


def _category(
    name: str,
    w: Range,
    d: Range,
    h: Range,
    colors: tuple[str, ...],
    build: PartBuilder = _single_box,
    mount: Range | None = None,
) -> Category:
    round_ = build in (_lamp, _plant, _coat_rack, _cylinder)
    return Category(
        name=name,
        size_range_m=(w, d, h),
        colors=colors,
        build=build,
        mount_height_range_m=mount,
        round=round_,
    )


CATEGORIES: dict[str, Category] = {
    c.name: c
    for c in (
        _category(
            "bed", (0.9, 1.8), (1.95, 2.1), (0.5, 0.65), ("white", "beige", "grey", "blue", "green"), _bed
        ),
        _category(
            "nightstand", (0.4, 0.5), (0.35, 0.45), (0.5, 0.6), ("light brown", "white", "brown"), _single_box
        ),
        _category(
            "wardrobe", (0.9, 2.0), (0.55, 0.65), (1.9, 2.2), ("white", "light brown", "brown", "grey")
        ),
        _category("dresser", (0.8, 1.4), (0.45, 0.55), (0.8, 1.0), ("white", "light brown", "brown")),
        _category("lamp", (0.35, 0.45), (0.35, 0.45), (1.4, 1.7), ("white", "beige", "yellow"), _lamp),
        _category("toilet", (0.38, 0.42), (0.62, 0.7), (0.75, 0.82), ("white",), _toilet),
        _category("sink", (0.5, 0.9), (0.45, 0.6), (0.85, 0.9), ("white", "grey", "light brown"), _sink),
        _category("bathtub", (1.5, 1.8), (0.7, 0.8), (0.5, 0.6), ("white",)),
        _category("shower", (0.8, 1.0), (0.8, 1.0), (2.0, 2.1), ("silver", "white"), _shower),
        _category("washing machine", (0.6, 0.6), (0.6, 0.62), (0.85, 0.85), ("white", "silver")),
        _category("mirror", (0.5, 0.9), (0.03, 0.03), (0.6, 0.9), ("silver",), mount=(1.05, 1.3)),
        _category("refrigerator", (0.6, 0.8), (0.65, 0.75), (1.7, 1.95), ("white", "silver", "black")),
        _category(
            "oven", (0.6, 0.6), (0.6, 0.62), (0.88, 0.92), ("white", "black", "silver"), _topped(DARK, 0.03)
        ),
        _category(
            "counter",
            (1.0, 2.4),
            (0.6, 0.62),
            (0.88, 0.92),
            ("white", "light brown", "grey"),
            _topped(COLORS["grey"], 0.04),
        ),
        _category("dishwasher", (0.6, 0.6), (0.6, 0.6), (0.84, 0.86), ("white", "silver")),
        _category("microwave", (0.45, 0.55), (0.34, 0.4), (0.27, 0.32), ("white", "black", "silver")),
        _category("cabinet", (0.6, 1.2), (0.4, 0.5), (0.8, 1.2), ("white", "light brown", "brown", "grey")),
        _category(
            "table",
            (1.2, 1.8),
            (0.8, 1.0),
            (0.74, 0.77),
            ("light brown", "brown", "white", "black"),
            _topped(WOOD, 0.04),
        ),
        _category(
            "chair",
            (0.42, 0.5),
            (0.46, 0.54),
            (0.85, 0.95),
            ("brown", "black", "white", "red", "blue", "grey"),
            _chair,
        ),
        _category(
            "sofa",
            (1.6, 2.4),
            (0.85, 0.95),
            (0.8, 0.9),
            ("grey", "blue", "beige", "red", "green", "brown", "black"),
            _sofa,
        ),
        _category(
            "armchair",
            (0.75, 0.95),
            (0.8, 0.9),
            (0.8, 0.9),
            ("grey", "blue", "beige", "red", "green", "brown"),
            _sofa,
        ),
        _category(
            "coffee table", (0.8, 1.2), (0.5, 0.7), (0.4, 0.46), ("light brown", "brown", "white", "black")
        ),
        _category("tv", (0.9, 1.4), (0.08, 0.1), (0.6, 0.85), ("black",), _tv),
        _category(
            "tv stand", (1.2, 1.8), (0.4, 0.5), (0.45, 0.55), ("light brown", "white", "black", "brown")
        ),
        _category("shelf", (0.6, 1.2), (0.3, 0.4), (1.6, 2.0), ("light brown", "white", "brown", "black")),
        _category("plant", (0.3, 0.45), (0.3, 0.45), (1.1, 1.6), ("green",), _plant),
        _category(
            "desk",
            (1.0, 1.6),
            (0.55, 0.75),
            (0.74, 0.77),
            ("light brown", "white", "black", "brown"),
            _topped(WOOD, 0.04),
        ),
        _category("laptop", (0.32, 0.36), (0.22, 0.25), (0.22, 0.25), ("silver", "black"), _laptop),
        _category(
            "picture",
            (0.4, 1.0),
            (0.03, 0.03),
            (0.3, 0.8),
            ("red", "blue", "yellow", "green", "orange", "pink"),
            mount=(1.2, 1.5),
        ),
        _category(
            "stool",
            (0.35, 0.4),
            (0.35, 0.4),
            (0.6, 0.75),
            ("light brown", "black", "red", "white"),
            _cylinder,
        ),
        _category(
            "bench", (1.0, 1.4), (0.35, 0.45), (0.44, 0.48), ("light brown", "brown", "white", "black")
        ),
        _category(
            "coat rack", (0.4, 0.45), (0.4, 0.45), (1.7, 1.8), ("black", "brown", "light brown"), _coat_rack
        ),
        _category(
            "trash can",
            (0.25, 0.35),
            (0.25, 0.35),
            (0.4, 0.65),
            ("silver", "grey", "black", "white"),
            _cylinder,
        ),
        # What furnished homes hold besides the generator's furniture: for imported scenes, their
        # labels and open-vocabulary targets. ROOM_PRIORS does not place them, so generated homes
        # (and the evaluation's episodes) stay as they were.
        _category("rug", (1.2, 2.4), (0.8, 1.7), (0.005, 0.015), ("red", "beige", "grey", "blue", "brown")),
        _category("curtain", (1.0, 2.0), (0.05, 0.1), (2.0, 2.4), ("white", "beige", "grey", "blue", "red")),
        _category(
            "ceiling light", (0.3, 0.6), (0.3, 0.6), (0.1, 0.4), ("white", "yellow"), _cylinder, (1.9, 2.2)
        ),
        _category("shoe rack", (0.6, 1.0), (0.28, 0.35), (0.4, 1.0), ("black", "brown", "white")),
        _category("rack", (0.4, 1.0), (0.3, 0.45), (0.5, 1.5), ("silver", "black", "light brown")),
        _category("tableware", (0.2, 0.4), (0.2, 0.4), (0.03, 0.1), ("white", "grey")),
        _category("vase", (0.12, 0.25), (0.12, 0.25), (0.2, 0.5), ("white", "blue", "green"), _cylinder),
        _category("clock", (0.25, 0.4), (0.04, 0.06), (0.25, 0.4), ("white", "black"), mount=(1.6, 1.9)),
        _category("cushion", (0.4, 0.5), (0.4, 0.5), (0.12, 0.18), ("red", "blue", "beige", "grey", "green")),
        _category("book", (0.15, 0.25), (0.03, 0.06), (0.2, 0.3), ("red", "blue", "green", "black")),
        _category("kettle", (0.15, 0.2), (0.15, 0.2), (0.2, 0.25), ("silver", "white", "black"), _cylinder),
        _category("toaster", (0.25, 0.3), (0.15, 0.2), (0.18, 0.2), ("silver", "white", "black")),
        _category("coffee maker", (0.2, 0.3), (0.25, 0.35), (0.3, 0.4), ("black", "silver")),
        _category("fan", (0.35, 0.45), (0.35, 0.45), (1.0, 1.3), ("white", "black"), _cylinder),
        _category("radiator", (0.6, 1.2), (0.08, 0.12), (0.5, 0.7), ("white",)),
        _category("air conditioner", (0.8, 1.0), (0.2, 0.3), (0.28, 0.32), ("white",), mount=(2.0, 2.2)),
    )
}


@dataclass(frozen=True)
class PlacementRule:
    """How a room type places one category: count range, probability, placement, anchor category."""

    category: str
    count: tuple[int, int]
    probability: float
    placement: Placement
    anchor: str | None = None
    gap_m: float = 0.02


def _rule(
    category: str,
    lo: int,
    hi: int,
    p: float,
    placement: Placement,
    anchor: str | None = None,
    gap_m: float = 0.02,
) -> PlacementRule:
    return PlacementRule(category, (lo, hi), p, placement, anchor, gap_m)


ROOM_PRIORS: dict[RoomType, tuple[PlacementRule, ...]] = {
    "bedroom": (
        _rule("bed", 1, 1, 1.0, "wall"),
        _rule("nightstand", 1, 2, 0.85, "beside", "bed"),
        _rule("wardrobe", 1, 1, 0.75, "wall"),
        _rule("dresser", 1, 1, 0.4, "wall"),
        _rule("desk", 1, 1, 0.2, "wall"),
        _rule("chair", 1, 1, 1.0, "front_of", "desk", 0.05),
        _rule("tv stand", 1, 1, 0.15, "opposite", "bed"),
        _rule("tv", 1, 1, 1.0, "on", "tv stand"),
        _rule("lamp", 1, 1, 0.3, "corner"),
        _rule("plant", 1, 1, 0.3, "corner"),
        _rule("picture", 1, 2, 0.6, "wall_mounted"),
        _rule("mirror", 1, 1, 0.2, "wall_mounted"),
    ),
    "bathroom": (
        _rule("bathtub", 1, 1, 0.6, "corner"),
        _rule("shower", 1, 1, 0.5, "corner"),
        _rule("toilet", 1, 1, 1.0, "wall"),
        _rule("sink", 1, 1, 1.0, "wall"),
        _rule("mirror", 1, 1, 0.8, "wall_mounted"),
        _rule("washing machine", 1, 1, 0.3, "wall"),
        _rule("cabinet", 1, 1, 0.25, "wall"),
        _rule("trash can", 1, 1, 0.4, "corner"),
        _rule("plant", 1, 1, 0.15, "corner"),
    ),
    "kitchen": (
        _rule("counter", 1, 2, 1.0, "wall"),
        _rule("refrigerator", 1, 1, 1.0, "wall"),
        _rule("oven", 1, 1, 1.0, "wall"),
        _rule("sink", 1, 1, 0.9, "wall"),
        _rule("dishwasher", 1, 1, 0.5, "wall"),
        _rule("microwave", 1, 1, 0.6, "on", "counter"),
        _rule("cabinet", 1, 1, 0.4, "wall"),
        _rule("table", 1, 1, 0.45, "center"),
        _rule("chair", 2, 4, 1.0, "around", "table", 0.08),
        _rule("stool", 1, 2, 0.25, "wall"),
        _rule("trash can", 1, 1, 0.6, "corner"),
        _rule("plant", 1, 1, 0.2, "corner"),
    ),
    "living room": (
        _rule("sofa", 1, 1, 1.0, "wall"),
        _rule("coffee table", 1, 1, 0.8, "front_of", "sofa", 0.4),
        _rule("tv stand", 1, 1, 0.9, "opposite", "sofa"),
        _rule("tv", 1, 1, 1.0, "on", "tv stand"),
        _rule("armchair", 1, 2, 0.6, "wall"),
        _rule("shelf", 1, 2, 0.6, "wall"),
        _rule("cabinet", 1, 1, 0.3, "wall"),
        _rule("plant", 1, 3, 0.75, "corner"),
        _rule("lamp", 1, 1, 0.5, "corner"),
        _rule("picture", 1, 2, 0.7, "wall_mounted"),
    ),
    "dining room": (
        _rule("table", 1, 1, 1.0, "center"),
        _rule("chair", 4, 6, 1.0, "around", "table", 0.08),
        _rule("cabinet", 1, 1, 0.5, "wall"),
        _rule("shelf", 1, 1, 0.3, "wall"),
        _rule("plant", 1, 2, 0.5, "corner"),
        _rule("picture", 1, 2, 0.6, "wall_mounted"),
    ),
    "office": (
        _rule("desk", 1, 2, 1.0, "wall"),
        _rule("chair", 1, 1, 1.0, "front_of", "desk", 0.05),
        _rule("laptop", 1, 1, 0.7, "on", "desk"),
        _rule("shelf", 1, 2, 0.8, "wall"),
        _rule("cabinet", 1, 1, 0.5, "wall"),
        _rule("armchair", 1, 1, 0.2, "wall"),
        _rule("plant", 1, 1, 0.4, "corner"),
        _rule("trash can", 1, 1, 0.4, "corner"),
        _rule("lamp", 1, 1, 0.3, "corner"),
        _rule("picture", 1, 1, 0.4, "wall_mounted"),
    ),
    "hallway": (
        _rule("bench", 1, 1, 0.35, "wall"),
        _rule("coat rack", 1, 1, 0.35, "corner"),
        _rule("cabinet", 1, 1, 0.25, "wall"),
        _rule("plant", 1, 1, 0.35, "corner"),
        _rule("picture", 1, 2, 0.5, "wall_mounted"),
        _rule("mirror", 1, 1, 0.2, "wall_mounted"),
    ),
}

KITCHENETTE: tuple[PlacementRule, ...] = (
    _rule("counter", 1, 1, 1.0, "wall"),
    _rule("refrigerator", 1, 1, 1.0, "wall"),
    _rule("oven", 1, 1, 1.0, "wall"),
    _rule("sink", 1, 1, 1.0, "wall"),
)
"""What a living room adds when the home has no kitchen (an open kitchen)."""

FLOOR_COLORS: dict[RoomType, Vec3] = {
    "bedroom": (0.72, 0.6, 0.45),
    "bathroom": (0.78, 0.8, 0.82),
    "kitchen": (0.66, 0.66, 0.62),
    "living room": (0.62, 0.47, 0.32),
    "dining room": (0.6, 0.45, 0.3),
    "office": (0.55, 0.55, 0.6),
    "hallway": (0.58, 0.5, 0.42),
    "unknown": (0.6, 0.58, 0.55),
}

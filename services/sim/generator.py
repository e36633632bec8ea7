"""Procedural homes: rooms, walls with doors, corridors, and furniture placed by room-type priors.

``generate_scene(seed)`` draws, from one seeded generator and nothing else, a home of 3 to 8 rooms
and 40 to 200 m²:

1. **Layout.** Either a *corridor* plan (a hallway along the long axis with rooms on one or both sides
   and sometimes one room across its end) or a *partition* plan (the footprint split recursively, no
   hallway). Coordinates lie on a 5 cm lattice so walls line up with grid cells.
2. **Room types** by size and need: the largest room is the living room, the smallest ones bathrooms;
   a home without a kitchen gets an open kitchen in its living room.
3. **Doors** connect every room: in a corridor plan each room opens onto the hallway; in a partition
   plan a random spanning tree of the adjacency graph, bathrooms as leaves; a few extra doors between
   neighbours. Walls are the union of room edges minus door gaps.
4. **Objects** follow :data:`~sage.services.sim.categories.ROOM_PRIORS`. Each candidate placement must
   stay inside its room, clear of other objects and of the area in front of doors, keep the navigable
   space (true geometry inflated by the base radius) one connected piece, also for a base wider by
   ``passage_margin_m`` (so a planner with a safety margin finds the same passages), and keep every
   object placed so far reachable to within ``reach_distance_m`` by that wider base; a candidate that
   fails is redrawn, and an object that fails every try is left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy import ndimage

from sage.services.sim.categories import (
    CATEGORIES,
    COLORS,
    FLOOR_COLORS,
    KITCHENETTE,
    ROOM_PRIORS,
    PlacementRule,
)
from sage.services.sim.config import GeneratorConfig
from sage.services.sim.geometry import (
    Solid,
    footprint_window,
    paint_footprint,
    part_solid,
    rasterize,
    wall_solid,
)
from sage.services.sim.grid import GridSpec
from sage.services.sim.navgrid import components, navigable_mask, near_mask
from sage.services.sim.scene import Door, ObjectPose, Room, RoomType, Scene, SceneObject, Wall

LATTICE_M = 0.05
TYPE_ORDER: tuple[RoomType, ...] = (
    "living room",
    "bedroom",
    "bathroom",
    "kitchen",
    "bedroom",
    "dining room",
    "office",
    "bathroom",
)
"""Room types in the order a home of k rooms (hallway aside) takes them."""

SIDE_YAW = {"s": 0.0, "n": math.pi, "w": -math.pi / 2.0, "e": math.pi / 2.0}
OPPOSITE = {"s": "n", "n": "s", "w": "e", "e": "w"}


class GenerationError(RuntimeError):
    """No valid layout was found within the configured number of attempts."""


def _snap(value: float) -> float:
    return round(round(value / LATTICE_M) * LATTICE_M, 4)


@dataclass(frozen=True)
class Rect:
    """An axis-aligned room rectangle (wall centre lines)."""

    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def area(self) -> float:
        return (self.x1 - self.x0) * (self.y1 - self.y0)

    @property
    def long_side(self) -> float:
        return max(self.x1 - self.x0, self.y1 - self.y0)


@dataclass
class Layout:
    """Rooms, their types and the doors between them, before walls and furniture."""

    rects: list[Rect]
    types: list[RoomType]
    doors: list[tuple[int, int]] = field(default_factory=list)


def _shared_edge(a: Rect, b: Rect) -> tuple[Literal["x", "y"], float, float, float] | None:
    """The segment two rectangles share: (wall direction, line coordinate, start, end) or None."""
    for line_a, line_b, coord in ((a.x1, b.x0, a.x1), (b.x1, a.x0, a.x0)):
        if math.isclose(line_a, line_b, abs_tol=1e-6):
            lo, hi = max(a.y0, b.y0), min(a.y1, b.y1)
            if hi - lo > 1e-6:
                return "y", coord, lo, hi
    for line_a, line_b, coord in ((a.y1, b.y0, a.y1), (b.y1, a.y0, a.y0)):
        if math.isclose(line_a, line_b, abs_tol=1e-6):
            lo, hi = max(a.x0, b.x0), min(a.x1, b.x1)
            if hi - lo > 1e-6:
                return "x", coord, lo, hi
    return None


class _Planner:
    """Draws layouts; one instance per scene, holding the seeded generator."""

    def __init__(self, rng: np.random.Generator, config: GeneratorConfig) -> None:
        self.rng = rng
        self.cfg = config
        self.jamb_m = 0.15 + config.wall_thickness_m / 2.0

    def door_fits(self, a: Rect, b: Rect) -> bool:
        edge = _shared_edge(a, b)
        return edge is not None and edge[3] - edge[2] >= self.cfg.door_width_m + 2 * self.jamb_m

    def footprint(self, area: float, aspect_range: tuple[float, float]) -> tuple[float, float]:
        aspect = self.rng.uniform(*aspect_range)
        height = math.sqrt(area / aspect)
        return _snap(area / height), _snap(height)

    def split_lengths(self, total: float, count: int) -> list[float] | None:
        """``count`` lattice lengths, each at least the minimum room side, summing to ``total``."""
        slack = total - count * self.cfg.min_room_side_m
        if slack < 0:
            return None
        shares = self.rng.dirichlet(np.full(count, 2.0)) * slack
        cuts = [_snap(v) for v in np.cumsum(self.cfg.min_room_side_m + shares)[:-1]]
        edges = [0.0, *cuts, total]
        lengths = [edges[i + 1] - edges[i] for i in range(count)]
        return lengths if min(lengths) >= self.cfg.min_room_side_m - 1e-6 else None

    def corridor(self, n_rooms: int, area: float) -> Layout | None:
        """A hallway along x with rooms on one or both sides and maybe one room across its end."""
        cfg, rng = self.cfg, self.rng
        width, height = self.footprint(area, (1.3, 2.3))
        hall = _snap(rng.uniform(*cfg.hallway_width_range_m))
        min_depth = max(cfg.min_room_side_m, 2.6)
        k = n_rooms - 1
        end_width = _snap(rng.uniform(2.6, 4.2)) if k >= 3 and rng.random() < 0.5 else 0.0
        band_rooms = k - (1 if end_width else 0)
        double = band_rooms >= 2 and height >= 2 * min_depth + hall and rng.random() < 0.85
        length = round(width - end_width, 4)
        if double:
            low_depth = _snap(rng.uniform(min_depth, height - hall - min_depth))
            hall_y = (low_depth, round(low_depth + hall, 4))
            bands = [(0.0, low_depth), (hall_y[1], height)]
            n_low = int(rng.integers(1, band_rooms))
            counts = [n_low, band_rooms - n_low]
        else:
            if height - hall < min_depth:
                return None
            hall_y = (0.0, hall)
            bands = [(hall, height)]
            counts = [band_rooms]
        rects = [Rect(0.0, hall_y[0], length, hall_y[1])]
        types: list[RoomType] = ["hallway"]
        for (y0, y1), count in zip(bands, counts, strict=True):
            widths = self.split_lengths(length, count)
            if widths is None:
                return None
            x = 0.0
            for w in widths:
                rects.append(Rect(round(x, 4), y0, round(x + w, 4), y1))
                x += w
        if end_width:
            rects.append(Rect(length, 0.0, width, height))
        layout = Layout(rects=rects, types=types + self.room_types(rects[1:]))
        for i in range(1, len(rects)):
            if not self.door_fits(rects[0], rects[i]):
                return None
            layout.doors.append((0, i))
        self.extra_doors(layout, exclude=0)
        return layout

    def partition(self, n_rooms: int, area: float) -> Layout | None:
        """The footprint split recursively along long sides; doors on a random spanning tree."""
        width, height = self.footprint(area, (1.0, 1.7))
        rects = [Rect(0.0, 0.0, width, height)]
        min_side = self.cfg.min_room_side_m
        while len(rects) < n_rooms:
            splittable = [i for i, r in enumerate(rects) if r.long_side >= 2 * min_side]
            if not splittable:
                return None
            weights = np.array([rects[i].area for i in splittable])
            r = rects.pop(splittable[int(self.rng.choice(len(splittable), p=weights / weights.sum()))])
            along_x = (r.x1 - r.x0) >= (r.y1 - r.y0)
            lo, hi = (r.x0, r.x1) if along_x else (r.y0, r.y1)
            cut = min(max(_snap(lo + self.rng.uniform(0.35, 0.65) * (hi - lo)), lo + min_side), hi - min_side)
            if along_x:
                rects += [Rect(r.x0, r.y0, cut, r.y1), Rect(cut, r.y0, r.x1, r.y1)]
            else:
                rects += [Rect(r.x0, r.y0, r.x1, cut), Rect(r.x0, cut, r.x1, r.y1)]
        layout = Layout(rects=rects, types=self.room_types(rects))
        if not self.spanning_doors(layout):
            return None
        self.extra_doors(layout, exclude=None)
        return layout

    def room_types(self, rects: list[Rect]) -> list[RoomType]:
        """Living room in the largest room, bathrooms in the smallest, the rest shuffled."""
        wanted = list(TYPE_ORDER[: len(rects)])
        order = sorted(range(len(rects)), key=lambda i: (-rects[i].area, i))
        types: list[RoomType | None] = [None] * len(rects)
        types[order[0]] = wanted.pop(0)
        baths = [t for t in wanted if t == "bathroom"]
        others = [t for t in wanted if t != "bathroom"]
        for i, t in zip(order[::-1][: len(baths)], baths, strict=True):
            types[i] = t
        rest = [i for i in order[1:] if types[i] is None]
        for i, t in zip(rest, [others[j] for j in self.rng.permutation(len(others))], strict=True):
            types[i] = t
        return [t for t in types if t is not None]

    def spanning_doors(self, layout: Layout) -> bool:
        """Connect all rooms: a random tree over non-bathrooms, each bathroom a leaf off a neighbour."""
        n = len(layout.rects)
        adjacent = {
            (i, j)
            for i in range(n)
            for j in range(i + 1, n)
            if self.door_fits(layout.rects[i], layout.rects[j])
        }
        is_bath = [t == "bathroom" for t in layout.types]
        main = [i for i in range(n) if not is_bath[i]]
        connected = {main[0]}
        while len(connected) < len(main):
            frontier = sorted(
                (i, j)
                for (i, j) in adjacent
                if (i in connected) != (j in connected) and not is_bath[i] and not is_bath[j]
            )
            if not frontier:
                return False
            edge = frontier[int(self.rng.integers(len(frontier)))]
            layout.doors.append(edge)
            connected.update(edge)
        for b in (i for i in range(n) if is_bath[i]):
            hosts = sorted(j for j in main if (min(b, j), max(b, j)) in adjacent)
            if not hosts:
                return False
            host = hosts[int(self.rng.integers(len(hosts)))]
            layout.doors.append((min(b, host), max(b, host)))
        return True

    def extra_doors(self, layout: Layout, exclude: int | None) -> None:
        """A few more doors between neighbouring living spaces (never into bathrooms)."""
        n = len(layout.rects)
        for i in range(n):
            for j in range(i + 1, n):
                if (
                    exclude in (i, j)
                    or (i, j) in layout.doors
                    or "bathroom" in (layout.types[i], layout.types[j])
                ):
                    continue
                if self.door_fits(layout.rects[i], layout.rects[j]) and self.rng.random() < 0.2:
                    layout.doors.append((i, j))


def _door_records(layout: Layout, rng: np.random.Generator, config: GeneratorConfig) -> list[Door]:
    jamb = 0.15 + config.wall_thickness_m / 2.0
    half = config.door_width_m / 2.0
    doors = []
    for i, j in layout.doors:
        edge = _shared_edge(layout.rects[i], layout.rects[j])
        assert edge is not None
        axis, coord, lo, hi = edge
        center = _snap(rng.uniform(lo + jamb + half, hi - jamb - half))
        center = min(max(center, lo + jamb + half), hi - jamb - half)
        xy = (center, coord) if axis == "x" else (coord, center)
        doors.append(Door(center_xy=xy, width_m=config.door_width_m, axis=axis, room_ids=(i + 1, j + 1)))
    return doors


def _walls(rects: list[Rect], doors: list[Door], config: GeneratorConfig) -> list[Wall]:
    """Union of all room edges per line, minus door gaps; outer ends stretched to close corners."""
    lines: dict[tuple[str, float], list[tuple[float, float]]] = {}
    for r in rects:
        for axis, coord, lo, hi in (
            ("x", r.y0, r.x0, r.x1),
            ("x", r.y1, r.x0, r.x1),
            ("y", r.x0, r.y0, r.y1),
            ("y", r.x1, r.y0, r.y1),
        ):
            lines.setdefault((axis, round(coord, 4)), []).append((lo, hi))
    gaps: dict[tuple[str, float], list[tuple[float, float]]] = {}
    for d in doors:
        coord, along = (d.center_xy[1], d.center_xy[0]) if d.axis == "x" else (d.center_xy[0], d.center_xy[1])
        gaps.setdefault((d.axis, round(coord, 4)), []).append((along - d.width_m / 2, along + d.width_m / 2))
    half_t = config.wall_thickness_m / 2.0
    walls = []
    for key in sorted(lines):
        axis, coord = key
        for lo, hi in _union(lines[key]):
            pieces = [(lo, hi, True, True)]
            for g0, g1 in sorted(gaps.get(key, [])):
                pieces = [p for a, b, ea, eb in pieces for p in _cut(a, b, ea, eb, g0, g1)]
            for a, b, ext_a, ext_b in pieces:
                a -= half_t if ext_a else 0.0
                b += half_t if ext_b else 0.0
                if b - a < 1e-3:
                    continue
                start, end = ((a, coord), (b, coord)) if axis == "x" else ((coord, a), (coord, b))
                walls.append(
                    Wall(
                        start_xy=(round(start[0], 4), round(start[1], 4)),
                        end_xy=(round(end[0], 4), round(end[1], 4)),
                        thickness_m=config.wall_thickness_m,
                        height_m=config.wall_height_m,
                    )
                )
    return walls


def _union(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    merged: list[tuple[float, float]] = []
    for lo, hi in sorted(intervals):
        if merged and lo <= merged[-1][1] + 1e-6:
            merged[-1] = (merged[-1][0], max(merged[-1][1], hi))
        else:
            merged.append((lo, hi))
    return merged


def _cut(
    a: float, b: float, ext_a: bool, ext_b: bool, g0: float, g1: float
) -> list[tuple[float, float, bool, bool]]:
    if g1 <= a or g0 >= b:
        return [(a, b, ext_a, ext_b)]
    out = []
    if g0 > a:
        out.append((a, g0, ext_a, False))
    if g1 < b:
        out.append((g1, b, False, ext_b))
    return out


@dataclass
class _Placed:
    obj: SceneObject
    room: int
    side: str | None
    aabb: tuple[float, float, float, float, float, float]
    reach: tuple[tuple[int, int], tuple[int, int], np.ndarray]


class _Furnisher:
    """Places objects one by one, keeping the home navigable and every object reachable."""

    def __init__(
        self,
        rng: np.random.Generator,
        config: GeneratorConfig,
        rects: list[Rect],
        walls: list[Wall],
        doors: list[Door],
    ) -> None:
        self.rng = rng
        self.cfg = config
        lo = (min(r.x0 for r in rects), min(r.y0 for r in rects))
        hi = (max(r.x1 for r in rects), max(r.y1 for r in rects))
        self.grid = GridSpec.covering(lo, hi, config.grid_resolution_m, margin_m=0.5)
        self.obstacles = rasterize(self.grid, [wall_solid(w) for w in walls], 0.0, config.body_height_m)
        gx, gy = self.grid.centers()
        self.inside = np.zeros(self.grid.shape, dtype=bool)
        for r in rects:
            self.inside |= (gx > r.x0) & (gx < r.x1) & (gy > r.y0) & (gy < r.y1)
        self.radii_m = (config.robot_radius_m, config.robot_radius_m + config.passage_margin_m)
        self.navigable = [
            navigable_mask(self.obstacles, self.inside, r, self.grid.resolution_m) for r in self.radii_m
        ]
        self.door_zones = self._door_zones(doors)
        self.placed: list[_Placed] = []
        self.interiors = [
            (
                r.x0 + config.wall_thickness_m / 2,
                r.y0 + config.wall_thickness_m / 2,
                r.x1 - config.wall_thickness_m / 2,
                r.y1 - config.wall_thickness_m / 2,
            )
            for r in rects
        ]

    def connected(self, masks: list[np.ndarray] | None = None) -> bool:
        """Is free space one piece for the base and for the wider base?"""
        return all(components(m)[1] == 1 for m in (masks if masks is not None else self.navigable))

    def _door_zones(self, doors: list[Door]) -> list[tuple[float, float, float, float]]:
        zones = []
        reach = self.cfg.door_clearance_m + self.cfg.wall_thickness_m / 2
        for d in doors:
            half = d.width_m / 2 + 0.15
            x, y = d.center_xy
            zones.append(
                (x - half, y - reach, x + half, y + reach)
                if d.axis == "x"
                else (x - reach, y - half, x + reach, y + half)
            )
        return zones

    def furnish(self, room_index: int, rules: tuple[PlacementRule, ...]) -> None:
        for rule in rules:
            if self.rng.random() >= rule.probability:
                continue
            count = int(self.rng.integers(rule.count[0], rule.count[1] + 1))
            if rule.anchor is not None:
                anchors = [p for p in self.placed if p.room == room_index and p.obj.category == rule.anchor]
                if not anchors:
                    continue
                anchor = anchors[int(self.rng.integers(len(anchors)))]
            else:
                anchor = None
            slots = self._around_slots(anchor) if rule.placement == "around" and anchor else None
            placed = 0
            for _ in range(count * self.cfg.placement_attempts):
                if placed == count or (slots is not None and not slots):
                    break
                obj_or_none = self._candidate(room_index, rule, anchor, slots)
                if obj_or_none is not None and self._try_commit(room_index, *obj_or_none):
                    placed += 1

    def _size(self, category: str) -> tuple[float, float, float]:
        cat = CATEGORIES[category]
        (w0, w1), (d0, d1), (h0, h1) = cat.size_range_m
        w = round(float(self.rng.uniform(w0, w1)), 2)
        d = w if cat.round else round(float(self.rng.uniform(d0, d1)), 2)
        return w, d, round(float(self.rng.uniform(h0, h1)), 2)

    def _candidate(
        self,
        room: int,
        rule: PlacementRule,
        anchor: _Placed | None,
        slots: list[tuple[float, float, float]] | None,
    ) -> tuple[SceneObject, str | None, bool] | None:
        """A drawn object and pose for a rule, or None when the rule cannot apply here."""
        w, d, h = self._size(rule.category)
        x0, y0, x1, y1 = self.interiors[room]
        kind = rule.placement
        z = 0.0
        side: str | None = None
        if kind in ("wall", "corner", "wall_mounted", "opposite"):
            if kind == "opposite":
                if anchor is None or anchor.side is None:
                    return None
                side = OPPOSITE[anchor.side]
            else:
                side = self._pick_side(room)
            along_lo, along_hi = (x0, x1) if side in ("s", "n") else (y0, y1)
            if along_hi - along_lo < w:
                return None
            if kind == "corner":
                u = along_lo + w / 2 + 0.01 if self.rng.random() < 0.5 else along_hi - w / 2 - 0.01
            elif kind == "opposite":
                assert anchor is not None
                centre = anchor.obj.pose.x_m if side in ("s", "n") else anchor.obj.pose.y_m
                u = min(max(centre + self.rng.uniform(-0.3, 0.3), along_lo + w / 2), along_hi - w / 2)
            else:
                u = self.rng.uniform(along_lo + w / 2, along_hi - w / 2)
            inset = rule.gap_m + d / 2
            if kind == "wall_mounted":
                mount = CATEGORIES[rule.category].mount_height_range_m
                assert mount is not None
                z = round(float(self.rng.uniform(*mount)), 2)
                inset = 0.005 + d / 2
            x, y = {"s": (u, y0 + inset), "n": (u, y1 - inset), "w": (x0 + inset, u), "e": (x1 - inset, u)}[
                side
            ]
            yaw = SIDE_YAW[side]
        elif kind == "center":
            long_x = (x1 - x0) >= (y1 - y0)
            yaw = 0.0 if long_x else math.pi / 2
            ext_x, ext_y = (w, d) if long_x else (d, w)
            slack_x, slack_y = (x1 - x0) - ext_x, (y1 - y0) - ext_y
            if slack_x < 0 or slack_y < 0:
                return None
            x = (x0 + x1) / 2 + self.rng.uniform(-0.2, 0.2) * slack_x
            y = (y0 + y1) / 2 + self.rng.uniform(-0.2, 0.2) * slack_y
        elif anchor is None:
            return None
        elif kind == "on":
            aw, ad = anchor.obj.parts[0].size_m[:2]
            if w > aw - 0.05 or d > ad - 0.05:
                w = round(min(w, aw - 0.1), 2)
                d = round(min(d, ad - 0.05), 2)
                if w < CATEGORIES[rule.category].size_range_m[0][0] * 0.7 or d <= 0.02:
                    return None
            x, y, yaw = anchor.obj.pose.x_m, anchor.obj.pose.y_m, anchor.obj.pose.yaw_rad
            z = anchor.aabb[5]
            side = anchor.side
        else:
            ax, ay, ayaw = anchor.obj.pose.x_m, anchor.obj.pose.y_m, anchor.obj.pose.yaw_rad
            aw, ad = anchor.obj.parts[0].size_m[:2]
            if kind == "beside":
                offset = (aw / 2 + rule.gap_m + w / 2) * (1 if self.rng.random() < 0.5 else -1)
                lx, ly = offset, -ad / 2 + d / 2
                yaw = ayaw
                side = anchor.side
            elif kind == "front_of":
                lx, ly = 0.0, ad / 2 + rule.gap_m + d / 2
                yaw = ayaw + math.pi
            else:
                if not slots:
                    return None
                lx, ly, turn = slots.pop(int(self.rng.integers(len(slots))))
                lx += math.copysign(rule.gap_m + d / 2, lx) if turn in (math.pi / 2, -math.pi / 2) else 0.0
                ly += math.copysign(rule.gap_m + d / 2, ly) if turn in (0.0, math.pi) else 0.0
                yaw = ayaw + turn
            c, s = math.cos(ayaw), math.sin(ayaw)
            x, y = ax + c * lx - s * ly, ay + s * lx + c * ly
        return self._make(rule.category, (w, d, h), x, y, z, yaw), side, kind in ("on",)

    def _around_slots(self, table: _Placed) -> list[tuple[float, float, float]]:
        """Seat positions at a table's edges (table frame) and the turn that faces them to it."""
        tw, td = table.obj.parts[0].size_m[:2]
        per_side = max(1, int(tw // 0.6))
        slots = []
        for k in range(per_side):
            lx = -tw / 2 + (k + 0.5) * tw / per_side
            slots.append((lx, td / 2, math.pi))
            slots.append((lx, -td / 2, 0.0))
        slots.append((tw / 2, 0.0, math.pi / 2))
        slots.append((-tw / 2, 0.0, -math.pi / 2))
        return slots

    def _pick_side(self, room: int) -> str:
        x0, y0, x1, y1 = self.interiors[room]
        sides = ["s", "n", "w", "e"]
        lengths = np.array([x1 - x0, x1 - x0, y1 - y0, y1 - y0])
        return sides[int(self.rng.choice(4, p=lengths / lengths.sum()))]

    def _make(
        self, category: str, size: tuple[float, float, float], x: float, y: float, z: float, yaw: float
    ) -> SceneObject:
        cat = CATEGORIES[category]
        name = cat.colors[int(self.rng.integers(len(cat.colors)))]
        jitter = self.rng.uniform(-0.03, 0.03, 3)
        rgb = tuple(
            round(float(np.clip(c + j, 0.0, 1.0)), 3) for c, j in zip(COLORS[name], jitter, strict=True)
        )
        yaw = math.remainder(yaw, 2 * math.pi)
        return SceneObject(
            id=len(self.placed) + 1,
            category=category,
            color_name=name,
            color_rgb=(rgb[0], rgb[1], rgb[2]),
            pose=ObjectPose(x_m=round(x, 4), y_m=round(y, 4), z_m=round(z, 4), yaw_rad=round(yaw, 6)),
            parts=cat.build(*size),
        )

    def _try_commit(self, room: int, obj: SceneObject, side: str | None, on_anchor: bool) -> bool:
        solids = [part_solid(obj, p, {}) for p in obj.parts]
        aabb = _aabb(solids)
        x0, y0, x1, y1 = self.interiors[room]
        if not on_anchor and (
            aabb[0] < x0 - 1e-6 or aabb[1] < y0 - 1e-6 or aabb[3] > x1 + 1e-6 or aabb[4] > y1 + 1e-6
        ):
            return False
        if any(_overlap(aabb, p.aabb) for p in self.placed):
            return False
        if not on_anchor and any(_overlap_xy(aabb, z) for z in self.door_zones):
            return False
        body = [s for s in solids if s.overlaps_heights(0.0, self.cfg.body_height_m)]
        obstacles, navigable = self.obstacles, self.navigable
        if body and not on_anchor:
            obstacles, navigable = self._navigable_with(body)
            if not self.connected(navigable):
                return False
        reach = self._reach_zone(solids)
        candidate = _Placed(obj=obj, room=room, side=side, aabb=aabb, reach=reach)
        if not all(self._reachable(p, navigable[-1]) for p in [*self.placed, candidate]):
            return False
        self.obstacles, self.navigable = obstacles, navigable
        self.placed.append(candidate)
        return True

    def _navigable_with(self, solids: list[Solid]) -> tuple[np.ndarray, list[np.ndarray]]:
        """Obstacles and navigable masks after adding solids; only cells near them can change.

        A cell stops being navigable when it lies closer than the base radius (plus half a cell, as in
        :func:`~sage.services.sim.navgrid.navigable_mask`) to a new footprint cell, so a distance
        transform over a window around the footprint gives the same mask as recomputing everything.
        """
        res = self.grid.resolution_m
        footprint = np.zeros(self.grid.shape, dtype=bool)
        for s in solids:
            paint_footprint(footprint, self.grid, s)
        rows, cols = np.nonzero(footprint)
        if rows.size == 0:
            return self.obstacles, self.navigable
        pad = math.ceil((max(self.radii_m) + res / 2.0) / res) + 1
        r0, r1 = max(0, rows.min() - pad), min(self.grid.height, rows.max() + pad + 1)
        c0, c1 = max(0, cols.min() - pad), min(self.grid.width, cols.max() + pad + 1)
        dist = ndimage.distance_transform_edt(~footprint[r0:r1, c0:c1]) * res
        masks = []
        for radius, mask in zip(self.radii_m, self.navigable, strict=True):
            updated = mask.copy()
            updated[r0:r1, c0:c1] &= dist >= radius + res / 2.0
            masks.append(updated)
        return self.obstacles | footprint, masks

    def _reach_zone(self, solids: list[Solid]) -> tuple[tuple[int, int], tuple[int, int], np.ndarray]:
        res = self.grid.resolution_m
        pad = math.ceil(self.cfg.reach_distance_m / res) + 1
        windows = [w for w in (footprint_window(self.grid, s) for s in solids) if w is not None]
        r0 = max(0, min(w[0][0] for w in windows) - pad)
        r1 = min(self.grid.height, max(w[0][1] for w in windows) + pad)
        c0 = max(0, min(w[1][0] for w in windows) - pad)
        c1 = min(self.grid.width, max(w[1][1] for w in windows) + pad)
        full = np.zeros(self.grid.shape, dtype=bool)
        for s in solids:
            paint_footprint(full, self.grid, s)
        zone = near_mask(full[r0:r1, c0:c1], self.cfg.reach_distance_m, res)
        return (r0, r1), (c0, c1), zone

    @staticmethod
    def _reachable(placed: _Placed, navigable: np.ndarray) -> bool:
        (r0, r1), (c0, c1), zone = placed.reach
        return bool((navigable[r0:r1, c0:c1] & zone).any())


def _aabb(solids: list[Solid]) -> tuple[float, float, float, float, float, float]:
    corners = np.vstack([s.corners_xy() for s in solids])
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    return (
        float(lo[0]),
        float(lo[1]),
        min(s.z_min_m for s in solids),
        float(hi[0]),
        float(hi[1]),
        max(s.z_max_m for s in solids),
    )


def _overlap(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return all(a[i] < b[i + 3] - 1e-6 and b[i] < a[i + 3] - 1e-6 for i in range(3))


def _overlap_xy(a: tuple[float, ...], zone: tuple[float, float, float, float]) -> bool:
    return a[0] < zone[2] and zone[0] < a[3] and a[1] < zone[3] and zone[1] < a[4]


def generate_scene(seed: int, config: GeneratorConfig | None = None, num_rooms: int | None = None) -> Scene:
    """A furnished home drawn from ``seed`` alone (same seed, same scene, on any machine)."""
    cfg = config or GeneratorConfig()
    if num_rooms is not None and not cfg.min_rooms <= num_rooms <= cfg.max_rooms:
        raise ValueError(f"num_rooms must lie in [{cfg.min_rooms}, {cfg.max_rooms}], got {num_rooms}")
    rng = np.random.default_rng(seed)
    planner = _Planner(rng, cfg)
    for _ in range(cfg.max_layout_attempts):
        n = num_rooms if num_rooms is not None else int(rng.integers(cfg.min_rooms, cfg.max_rooms + 1))
        area = rng.uniform(max(cfg.min_area_m2, 11.0 * n), min(cfg.max_area_m2, 26.0 * n))
        use_corridor = n >= 7 or (n >= 4 and rng.random() < 0.6)
        layout = planner.corridor(n, area) if use_corridor else planner.partition(n, area)
        if layout is None:
            continue
        total = sum(r.area for r in layout.rects)
        if not cfg.min_area_m2 <= total <= cfg.max_area_m2:
            continue
        scene = _build(rng, cfg, layout, seed)
        if scene is not None:
            return scene
    raise GenerationError(f"no valid home found for seed {seed} in {cfg.max_layout_attempts} attempts")


def _build(rng: np.random.Generator, cfg: GeneratorConfig, layout: Layout, seed: int) -> Scene | None:
    doors = _door_records(layout, rng, cfg)
    walls = _walls(layout.rects, doors, cfg)
    rooms = []
    for i, (r, t) in enumerate(zip(layout.rects, layout.types, strict=True)):
        floor = tuple(round(float(np.clip(c + rng.uniform(-0.04, 0.04), 0, 1)), 3) for c in FLOOR_COLORS[t])
        rooms.append(
            Room(
                id=i + 1,
                room_type=t,
                polygon_xy=[(r.x0, r.y0), (r.x1, r.y0), (r.x1, r.y1), (r.x0, r.y1)],
                floor_color_rgb=(floor[0], floor[1], floor[2]),
            )
        )
    furnisher = _Furnisher(rng, cfg, layout.rects, walls, doors)
    if not furnisher.connected():
        return None
    has_kitchen = "kitchen" in layout.types
    for i, t in enumerate(layout.types):
        rules = ROOM_PRIORS[t] + (KITCHENETTE if t == "living room" and not has_kitchen else ())
        furnisher.furnish(i, rules)
    total = sum(r.area for r in layout.rects)
    return Scene(
        name=f"home-{seed}",
        kind="apartment" if total <= 100.0 else "house",
        seed=seed,
        wall_height_m=cfg.wall_height_m,
        rooms=rooms,
        walls=walls,
        doors=doors,
        objects=[p.obj for p in furnisher.placed],
    )

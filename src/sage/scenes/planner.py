"""Floor plans of procedural homes: room rectangles, room types, doors and walls.

The first half of :func:`~sage.scenes.generator.generate_scene` (steps 1 to 3 there). Every draw comes
from the caller's seeded generator, in a fixed order, so a seed gives the same plan on any machine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from sage.common.scene import Door, Room, RoomType, Wall
from sage.scenes.categories import FLOOR_COLORS
from sage.scenes.config import GeneratorConfig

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


class FloorPlanner:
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
            # max(): at height == 2 * min_depth + hall the difference can fall a rounding error short
            low_depth = _snap(rng.uniform(min_depth, max(min_depth, height - hall - min_depth)))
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


def door_records(layout: Layout, rng: np.random.Generator, config: GeneratorConfig) -> list[Door]:
    """Each planned door as a record: a gap drawn on the shared edge, clear of the jambs at its ends."""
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


def wall_records(rects: list[Rect], doors: list[Door], config: GeneratorConfig) -> list[Wall]:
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


def room_records(layout: Layout, rng: np.random.Generator) -> list[Room]:
    """The layout's rooms as scene records, numbered from 1, each floor colour varied a little."""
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
    return rooms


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

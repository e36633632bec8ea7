"""Furniture for a floor plan: objects placed one by one by room-type priors.

The second half of :func:`~sage.scenes.generator.generate_scene` (step 4 there). The furnisher keeps
the obstacle and navigable masks of what it placed so far, so each candidate is checked against a
small window around its footprint instead of the whole home.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from sage.common.geometry.grid import GridGeometry
from sage.common.scene import Door, ObjectPose, SceneObject, Wall
from sage.scenes.categories import CATEGORIES, COLORS, PlacementRule
from sage.scenes.config import GeneratorConfig
from sage.scenes.planner import Rect
from sage.services.sim.geometry import (
    Solid,
    footprint_window,
    paint_footprint,
    part_solid,
    rasterize,
    wall_solid,
)
from sage.services.sim.navgrid import components, navigable_mask, near_mask

SIDE_YAW = {"s": 0.0, "n": math.pi, "w": -math.pi / 2.0, "e": math.pi / 2.0}
OPPOSITE = {"s": "n", "n": "s", "w": "e", "e": "w"}


@dataclass
class _Placed:
    """An object kept, with what later candidates are checked against: room, wall side, box, reach zone."""

    obj: SceneObject
    room: int
    side: str | None
    aabb: tuple[float, float, float, float, float, float]
    reach: tuple[tuple[int, int], tuple[int, int], np.ndarray]


class Furnisher:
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
        self.grid = GridGeometry.covering(lo, hi, config.grid_resolution_m, margin_m=0.5)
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
        r0, r1 = max(0, rows.min() - pad), min(self.grid.rows, rows.max() + pad + 1)
        c0, c1 = max(0, cols.min() - pad), min(self.grid.cols, cols.max() + pad + 1)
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
        r1 = min(self.grid.rows, max(w[0][1] for w in windows) + pad)
        c0 = max(0, min(w[1][0] for w in windows) - pad)
        c1 = min(self.grid.cols, max(w[1][1] for w in windows) + pad)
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

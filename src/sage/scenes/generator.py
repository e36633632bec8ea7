"""Procedural homes: a floor plan (:mod:`.planner`) furnished by room-type priors (:mod:`.furnisher`).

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
4. **Objects** follow :data:`~sage.scenes.categories.ROOM_PRIORS`. Each candidate placement must
   stay inside its room, clear of other objects and of the area in front of doors, keep the navigable
   space (true geometry inflated by the base radius) one connected piece, also for a base wider by
   ``passage_margin_m`` (so a planner with a safety margin finds the same passages), and keep every
   object placed so far reachable to within ``reach_distance_m`` by that wider base; a candidate that
   fails is redrawn, and an object that fails every try is left out.
"""

from __future__ import annotations

import numpy as np

from sage.common.scene import Scene
from sage.scenes.categories import KITCHENETTE, ROOM_PRIORS
from sage.scenes.config import GeneratorConfig
from sage.scenes.furnisher import Furnisher
from sage.scenes.planner import FloorPlanner, Layout, door_records, room_records, wall_records


class GenerationError(RuntimeError):
    """No valid layout was found within the configured number of attempts."""


def generate_scene(seed: int, config: GeneratorConfig | None = None, num_rooms: int | None = None) -> Scene:
    """A furnished home drawn from ``seed`` alone (same seed, same scene, on any machine)."""
    cfg = config or GeneratorConfig()
    if num_rooms is not None and not cfg.min_rooms <= num_rooms <= cfg.max_rooms:
        raise ValueError(f"num_rooms must lie in [{cfg.min_rooms}, {cfg.max_rooms}], got {num_rooms}")
    rng = np.random.default_rng(seed)
    planner = FloorPlanner(rng, cfg)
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
    doors = door_records(layout, rng, cfg)
    walls = wall_records(layout.rects, doors, cfg)
    rooms = room_records(layout, rng)
    furnisher = Furnisher(rng, cfg, layout.rects, walls, doors)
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

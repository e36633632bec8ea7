"""The furnisher on its own: one walled room, furnished by its priors, stays navigable and in bounds."""

from __future__ import annotations

import numpy as np
import pytest

from sage.scenes.categories import ROOM_PRIORS
from sage.scenes.config import GeneratorConfig
from sage.scenes.furnisher import Furnisher
from sage.scenes.planner import Layout, Rect, wall_records

CONFIG = GeneratorConfig()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_furnished_room_keeps_its_objects_inside_and_reachable(seed: int) -> None:
    room = Rect(0.0, 0.0, 5.0, 4.0)
    layout = Layout(rects=[room], types=["living room"])
    walls = wall_records(layout.rects, [], CONFIG)
    furnisher = Furnisher(np.random.default_rng(seed), CONFIG, layout.rects, walls, [])
    furnisher.furnish(0, ROOM_PRIORS["living room"])
    assert furnisher.placed, "a 20 m2 living room gets some furniture"
    assert furnisher.connected()
    inner = CONFIG.wall_thickness_m / 2
    for placed in furnisher.placed:
        x0, y0, _, x1, y1, _ = placed.aabb
        assert room.x0 + inner - 1e-6 <= x0 and x1 <= room.x1 - inner + 1e-6
        assert room.y0 + inner - 1e-6 <= y0 and y1 <= room.y1 - inner + 1e-6
    assert [p.obj.id for p in furnisher.placed] == list(range(1, len(furnisher.placed) + 1))

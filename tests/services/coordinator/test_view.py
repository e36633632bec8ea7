"""The view writes one PNG per map after a short scripted search."""

from __future__ import annotations

from sage.services.coordinator.core import CoordinatorCore
from sage.services.coordinator.view import render_views


def test_render_views_writes_every_map(harness, tmp_path):
    core = CoordinatorCore()
    bed = harness.obj((6.0, 3.0), lambda w: 0.5)
    world = harness.world(core, harness.room(8.0, 6.0), (1.5, 3.0, 0.0), objects=[bed])
    core.start_task("t1", "bed", zero_shot_prompt="a bedroom", now_s=0.0)
    world.run_until(lambda w: w.now_s >= 3.0, max_s=3.0)
    files = render_views(core.snapshot(), tmp_path / "views")
    names = sorted(p.name for p in files)
    assert names == [
        "exploration_map.png",
        "overview.png",
        "relevance_detection.png",
        "relevance_exploration.png",
        "relevance_memory.png",
        "value_map_0.png",
        "value_map_1.png",
    ]
    assert all(p.stat().st_size > 5000 and p.read_bytes()[:4] == b"\x89PNG" for p in files)


def test_nothing_to_draw_before_a_map_arrives(tmp_path):
    assert render_views(CoordinatorCore().snapshot(), tmp_path) == []

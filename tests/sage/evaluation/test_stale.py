"""Stale memory in changing homes: the places a target left, the time spent there, the report section."""

from __future__ import annotations

from typing import Any

import pytest
from scene_helpers import box, room_scene

from sage.evaluation.stale import STALE_RADIUS_M, changing_homes_section, stale_fields
from sage.services.sim.config import SimConfig
from sage.services.sim.core import SimCore


def _sim() -> SimCore:
    """A room whose chair now stands at (6.5, 4.5); it used to stand at (1.5, 1.5)."""
    scene = room_scene(
        8.0, 6.0, [box(1, 6.5, 4.5, (0.5, 0.5, 0.9), "chair"), box(2, 4.0, 1.0, (1, 1, 1), "sofa")]
    )
    return SimCore(scene, SimConfig(start_pose=(4.0, 3.0, 0.0)), seed=0)


def _change(kind: str, category: str, before: tuple[float, float], applied: bool = True) -> dict[str, Any]:
    return {
        "kind": kind,
        "object_id": 1,
        "category": category,
        "before_xy": list(before),
        "after_xy": None,
        "applied": applied,
    }


def test_time_near_the_place_a_target_left_is_stale_time() -> None:
    sim = _sim()
    history = [_change("move", "chair", (1.5, 1.5))]
    near = [(1.5 + 0.1 * k, 1.5, 0.0) for k in range(10)]  # 10 steps of 0.1 s where the chair stood
    far = [(4.0, 3.0 + 0.1 * k, 0.0) for k in range(5)]
    fields = stale_fields(history, {"chair"}, sim, [(4.0, 3.0, 0.0), *near, *far], step_s=0.1)
    assert fields == {"target_changed": True, "stale_places": 1, "stale_time_s": pytest.approx(1.0)}
    assert all(abs(x - 1.5) <= STALE_RADIUS_M for x, _, _ in near)


def test_other_categories_undone_changes_and_places_refilled_are_not_stale() -> None:
    sim = _sim()
    trajectory = [(4.0, 3.0, 0.0), (1.5, 1.5, 0.0)]
    assert (
        stale_fields([_change("move", "sofa", (1.5, 1.5))], {"chair"}, sim, trajectory, 0.1)["stale_places"]
        == 0
    )
    undone = stale_fields(
        [_change("move", "chair", (1.5, 1.5), applied=False)], {"chair"}, sim, trajectory, 0.1
    )
    assert undone == {"target_changed": False, "stale_places": 0, "stale_time_s": 0.0}
    refilled = stale_fields([_change("remove", "chair", (6.4, 4.4))], {"chair"}, sim, trajectory, 0.1)
    assert refilled == {"target_changed": True, "stale_places": 0, "stale_time_s": 0.0}, (
        "a chair stands there"
    )


def _record(arm: str, scene: int, index: int, success: bool, stale_s: float) -> dict[str, Any]:
    return {
        "arm": arm,
        "scene_seed": scene,
        "start_index": 0,
        "query_index": index,
        "success": success,
        "spl": 0.5 if success else 0.0,
        "home_changes": [],
        "target_changed": index > 0,
        "stale_time_s": stale_s,
    }


def test_the_report_pairs_the_changed_target_queries() -> None:
    arms = {
        "sage": [_record("sage", s, i, i == 0, 20.0 if i else 0.0) for s in (1, 2) for i in range(3)],
        "sage_revision": [
            _record("sage_revision", s, i, True, 5.0 if i else 0.0) for s in (1, 2) for i in range(3)
        ],
    }
    lines, summary = changing_homes_section(arms)
    assert lines[0].startswith("## Changing homes")
    revision = summary["arms"]["sage_revision"]
    assert (
        revision["queries"] == 4 and summary["arms"]["sage"]["queries"] == 4
    )  # query 0 of each is unchanged
    assert revision["paired_to_reference"]["success"]["value"] == pytest.approx(1.0)
    assert revision["paired_to_reference"]["stale_time_s"]["value"] == pytest.approx(-15.0)
    static = {a: [{k: v for k, v in r.items() if k != "home_changes"} for r in rs] for a, rs in arms.items()}
    assert changing_homes_section(static) == ([], {})

"""The judge on hand-built scenes: SR and SPL worked out on paper, both success definitions, failure modes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.common.schemas import Pose, SearchResult
from sage.evaluation.judge import MIN_VISIBLE_PX, judge, judge_search, spl
from sage.evaluation.paths import any_angle_path
from sage.evaluation.success_region import success_region
from sage.services.sim.config import SimConfig
from sage.services.sim.core import SimCore

from .conftest import walled_scene

START = (1.0, 2.0, 0.0)
SHORTEST_M = 4.0  # from (1, 2) straight along y = 2 to x = 5.0, 1.0 m before the bed's footprint
GRID_TOLERANCE_M = 0.1  # cells are 5 cm; the region's edge and the start's snapping each cost up to one


def test_spl_is_eq_41() -> None:
    assert spl(True, 4.0, 5.0) == pytest.approx(0.8)
    assert spl(True, 4.0, 3.0) == 1.0  # executed path shorter than the shortest one: capped at 1
    assert spl(False, 4.0, 4.0) == 0.0
    assert spl(True, 0.0, 2.0) == 1.0  # started inside the success region
    assert spl(True, math.inf, 2.0) == 0.0


def test_success_at_the_bed_scores_shortest_over_executed(corridor_sim: SimCore) -> None:
    verdict = judge(corridor_sim, "bed", "bed", "found", "confirmed", START, (5.2, 2.0, 0.0), 5.0, 20.0)
    assert verdict.success and verdict.success_thesis
    assert verdict.shortest_path_in_view
    assert verdict.shortest_path_m == pytest.approx(SHORTEST_M, abs=GRID_TOLERANCE_M)
    assert verdict.spl == pytest.approx(verdict.shortest_path_m / 5.0)
    assert verdict.spl == pytest.approx(0.8, abs=0.02)
    assert verdict.failure_mode is None
    assert verdict.distance_to_target_m == pytest.approx(0.8, abs=1e-6)


def test_executed_path_shorter_than_the_shortest_gives_spl_one_and_says_so(corridor_sim: SimCore) -> None:
    verdict = judge(corridor_sim, "bed", "bed", "found", "confirmed", START, (5.2, 2.0, 0.0), 3.2, 20.0)
    assert verdict.success
    assert verdict.spl == 1.0
    assert verdict.path_below_shortest and verdict.to_json()["path_below_shortest"]
    honest = judge(corridor_sim, "bed", "bed", "found", "confirmed", START, (5.2, 2.0, 0.0), 5.0, 20.0)
    assert not honest.path_below_shortest


def test_a_timeout_facing_the_target_is_no_thesis_success(corridor_sim: SimCore) -> None:
    """The bed fills the final frame, but the query ran out of time: the thesis requires correct
    termination (section 4.5, "correct target visibility and episode termination"), so neither
    definition counts it."""
    verdict = judge(
        corridor_sim, "bed", "bed", "timeout", "time limit of 60 s reached", START, (5.2, 2.0, 0.0), 5.0, 60.0
    )
    assert not verdict.success and not verdict.success_thesis
    assert verdict.spl == verdict.spl_thesis == 0.0
    found = judge(corridor_sim, "bed", "bed", "found", "confirmed", START, (5.2, 2.0, 0.0), 5.0, 60.0)
    assert found.success_thesis


def test_success_from_afar_counts_for_the_thesis_only(corridor_sim: SimCore) -> None:
    """Declared found 3 m from the bed with the bed in view: the thesis definition accepts, the standard
    one (within 1.0 m) rejects; SPL follows each definition."""
    verdict = judge(corridor_sim, "bed", "bed", "found", "confirmed", START, (2.5, 2.0, 0.0), 1.5, 10.0)
    assert verdict.success_thesis
    assert not verdict.success
    assert verdict.spl == 0.0
    assert verdict.spl_thesis == 1.0  # 1.5 m driven, 4 m the shortest: capped at 1
    assert verdict.failure_mode == "stopped_at_wrong_object"


def test_facing_away_is_no_success(corridor_sim: SimCore) -> None:
    verdict = judge(corridor_sim, "bed", "bed", "found", "confirmed", START, (5.2, 2.0, math.pi), 5.0, 20.0)
    assert not verdict.success and not verdict.success_thesis
    assert verdict.failure_mode == "stopped_at_wrong_object"


@pytest.mark.parametrize(
    ("outcome", "reason", "max_px", "mode"),
    [
        ("not_found", "no frontiers and no memory nodes left", {}, "did_not_see_goal"),
        ("not_found", "no frontiers and no memory nodes left", {1: 5000}, "ignored_target"),
        ("timeout", "time limit of 60 s reached", {1: 5000}, "timeout"),
        ("timeout", "time limit of 60 s reached", {1: 50}, "did_not_see_goal"),
        ("not_found", "navigation failed: blocked", {}, "navigation_failure"),
    ],
)
def test_failure_modes(
    corridor_sim: SimCore, outcome: str, reason: str, max_px: dict[int, int], mode: str
) -> None:
    verdict = judge(
        corridor_sim, "bed", "bed", outcome, reason, START, (1.0, 2.0, math.pi), 3.0, 60.0, max_px
    )
    assert not verdict.success
    assert verdict.failure_mode == mode


def test_unknown_category_is_an_error(corridor_sim: SimCore) -> None:
    with pytest.raises(ValueError, match="sofa"):
        judge(corridor_sim, "sofa", "sofa", "found", "", START, START, 0.0, 0.0)


def test_success_region_needs_the_target_in_view(walled_sim: SimCore) -> None:
    """Cells within 1 m of the bed but behind the dividing wall do not count: the shortest path goes
    through the door instead of stopping at the wall."""
    gt = walled_sim.ground_truth
    region = success_region(walled_sim, "bed")
    near = gt.success_mask([1])
    gx, _ = gt.grid.centers()
    assert region.in_view
    assert (near & (gx < 4.0)).any(), "the distance criterion alone reaches through the wall"
    assert not (region.mask & (gx < 4.0)).any()
    assert region.mask.sum() > 50
    through_door = gt.geodesic_distance((1.0, 3.4), region.mask)
    through_wall = gt.geodesic_distance((1.0, 3.4), near)
    assert through_wall == pytest.approx(2.15, abs=GRID_TOLERANCE_M)
    # about 3.6 m to the door's near side, 0.4 m through it, 0.8 m up to y = 1.9 below the bed
    assert through_door == pytest.approx(4.8, abs=0.2)
    verdict = judge(
        walled_sim, "bed", "bed", "found", "", (1.0, 3.4, 0.0), (5.0, 2.2, math.pi / 2), 7.0, 30.0
    )
    assert verdict.shortest_path_grid_m == pytest.approx(through_door)
    assert verdict.shortest_path_m == pytest.approx(any_angle_path(gt, region.mask, (1.0, 3.4))[1])
    assert verdict.shortest_path_m < through_door
    assert verdict.success


def test_region_in_view_is_inside_the_distance_region(corridor_sim: SimCore) -> None:
    gt = corridor_sim.ground_truth
    region = success_region(corridor_sim, "bed")
    assert not np.any(region.mask & ~gt.success_mask([1]))
    inner = success_region(corridor_sim, "bed", margin_m=0.3)
    assert inner.mask.sum() < region.mask.sum()


def test_each_instance_must_be_near_and_in_view() -> None:
    """Next to the dividing wall the right-hand bed is near but hidden, the left-hand bed in view but
    3 m away: neither makes it a success, so the cell is not in the region either."""
    sim = SimCore(
        walled_scene(second_bed=True), SimConfig(start_pose=(2.0, 2.0, 0.0), raycast_threads=1), seed=0
    )
    spot = (3.7, 3.4)
    facing_left_bed = math.atan2(0.6 - spot[1], 0.7 - spot[0])
    assert sim.visible_pixels([2], (*spot, facing_left_bed))[2] >= MIN_VISIBLE_PX
    region = success_region(sim, "bed")
    assert not region.mask[sim.ground_truth.grid.to_cell(*spot)]
    assert region.mask[sim.ground_truth.grid.to_cell(1.7, 1.7)]  # in front of the left bed
    verdict = judge(sim, "bed", "bed", "found", "", (2.0, 2.0, 0.0), (*spot, facing_left_bed), 2.0, 10.0)
    assert verdict.success_thesis and not verdict.success


def test_a_live_search_result_is_judged_like_the_same_query_given_by_hand(corridor_sim: SimCore) -> None:
    result = SearchResult(
        task_id="t1",
        prompt="bed",
        outcome="found",
        reason="confirmed",
        start_pose=Pose(position=(1.0, 2.0, 0.0)),
        final_pose=Pose(position=(5.2, 2.0, 0.0)),
        path_length_m=5.0,
        elapsed_s=20.0,
    )
    by_hand = judge(corridor_sim, "bed", "bed", "found", "confirmed", START, (5.2, 2.0, 0.0), 5.0, 20.0)
    assert judge_search(result, "bed", corridor_sim) == by_hand

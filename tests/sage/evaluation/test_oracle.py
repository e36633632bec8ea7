"""The oracle drives to the nearest success cell and succeeds with SPL near 1."""

from __future__ import annotations

import itertools
import math

import pytest

from sage.evaluation.episode import judge_policy_run
from sage.evaluation.judge import distance_to_footprint
from sage.evaluation.oracle import goal_margin_m, oracle_goal, run_oracle_query
from sage.evaluation.paths import shortest_path_xy
from sage.evaluation.success_region import success_region
from sage.services.sim.config import NavigationConfig, SimConfig
from sage.services.sim.core import SimCore

from .conftest import corridor_scene


def test_oracle_reaches_each_target_by_about_the_shortest_path(fresh_corridor_sim: SimCore) -> None:
    sim = fresh_corridor_sim
    goal = oracle_goal(sim, "bed", (1.0, 2.0))
    assert goal is not None
    x, y, yaw = goal
    assert 5.0 < x < 6.0 and abs(y - 2.0) < 0.6
    assert yaw == pytest.approx(math.atan2(2.0 - y, 6.5 - x))
    run = run_oracle_query(sim, "bed", time_limit_s=60.0, step_s=0.1)
    verdict = judge_policy_run(sim, "bed", run)
    assert run.outcome == "found" and verdict.success
    assert verdict.spl > 0.85
    chair = judge_policy_run(sim, "chair", run_oracle_query(sim, "chair", time_limit_s=60.0, step_s=0.1))
    assert chair.success and chair.spl > 0.8


def test_oracle_and_shortest_path_go_round_the_wall(fresh_walled_sim: SimCore) -> None:
    sim = fresh_walled_sim
    gt = sim.ground_truth
    goal = oracle_goal(sim, "bed", (1.0, 3.4))
    assert goal is not None and goal[0] > 4.0
    region = success_region(sim, "bed").mask
    path = shortest_path_xy(gt, region, (1.0, 3.4))
    assert path[0] == gt.grid.cell_center(*gt.grid.to_cell(1.0, 3.4))
    assert min(y for _, y in path) < 1.4  # through the door
    length = sum(math.dist(a, b) for a, b in itertools.pairwise(path))
    assert length == pytest.approx(gt.geodesic_distance((1.0, 3.4), region), abs=1e-6)
    assert shortest_path_xy(gt, region, (-5.0, -5.0)) == []


def test_oracle_backs_off_when_nothing_close_has_the_target_in_view() -> None:
    """With a 0.55 m goal tolerance the oracle would aim within 0.35 m of the trash can, where the low
    can lies below the camera's view; it aims at the part of the region that sees it instead."""
    config = SimConfig(
        start_pose=(1.0, 2.0, 0.0), raycast_threads=1, navigation=NavigationConfig(xy_goal_tolerance_m=0.55)
    )
    sim = SimCore(corridor_scene(), config, seed=0)
    inner = success_region(sim, "trash can", goal_margin_m(sim))
    assert inner.mask.any() and not inner.in_view
    goal = oracle_goal(sim, "trash can", (1.0, 2.0))
    assert goal is not None
    can = sim.ground_truth.instances_of("trash can")[0]
    assert distance_to_footprint(goal[:2], can.footprint_xy) > 0.5
    region = success_region(sim, "trash can")
    assert region.in_view and region.mask[sim.ground_truth.grid.to_cell(goal[0], goal[1])]

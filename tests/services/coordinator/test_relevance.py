"""Relevance maps (eq. 39 times eq. 13), suppression, and the 0.8 exemption, by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.common.geometry.grid import GridGeometry
from sage.services.coordinator.config import CoordinatorConfig, RelevanceMapConfig
from sage.services.coordinator.relevance import RelevanceMap, radial_weight, relevance_weight
from sage.services.coordinator.visibility import VisibilityCaster

RES = 0.05
GEOMETRY = GridGeometry(60, 60, RES, 0.0, 0.0)
CASTER = VisibilityCaster(RES, 3.5)
ROBOT = (0.525, 1.525, 0.0)  # centre of cell (30, 10), looking along +x
AHEAD = (30, 20)  # 0.5 m straight ahead
AHEAD_XY = np.array([[1.025, 1.525]])


def cast(grid: np.ndarray, pose: tuple[float, float, float] = ROBOT):
    return CASTER.cast(grid, GEOMETRY, *pose, math.radians(70.0), 3.5)


def exploration_map(**overrides: object) -> RelevanceMap:
    # The DESIGN.md exploration parameters: range 3.0 m, sigma_r 0.2 of the range (0.6 m), sigma_theta 0.1 of
    # the 70 degree sector (7 deg), increment 0.5, no decay; query radius 0: the node's own cell.
    base = CoordinatorConfig().relevance.exploration.model_dump()
    base.update({"query_radius_m": 0.0, **overrides})
    rmap = RelevanceMap("exploration", RelevanceMapConfig(**base))
    rmap.set_geometry(GEOMETRY)
    return rmap


def test_eq39_radial_weight_and_the_combined_weight():
    # exp(-1^2 / (2 * 0.6^2)) = exp(-1.38889) = 0.249352
    assert radial_weight(np.array([0.0, 1.0]), 0.6) == pytest.approx([1.0, 0.249352], rel=1e-5)
    sigma_theta = math.radians(7.0)
    assert relevance_weight(np.array([1.0]), np.array([sigma_theta]), 0.6, sigma_theta) == pytest.approx(
        [0.249352 * math.exp(-0.5)], rel=1e-5
    )


def test_relevance_accumulates_and_suppresses_at_the_threshold():
    rmap = exploration_map()
    assert rmap.sigma_r_m == pytest.approx(0.6) and rmap.sigma_theta_rad == pytest.approx(math.radians(7.0))
    grid = np.zeros(GEOMETRY.shape, dtype=np.int8)
    view = cast(grid)
    # 0.5 m ahead, on the axis: 0.5 * exp(-0.25 / 0.72) * 1 = 0.353324 per update.
    rmap.update(view, steps=1)
    assert rmap.values()[AHEAD] == pytest.approx(0.353324, rel=1e-5)
    rmap.update(view, steps=1)
    assert rmap.values()[AHEAD] == pytest.approx(0.706648, rel=1e-5)
    assert rmap.suppressed(AHEAD_XY, np.array([0.0])).tolist() == [False]  # 0.71 < 1.0
    rmap.update(view, steps=1)
    assert rmap.values()[AHEAD] == pytest.approx(1.059972, rel=1e-5)
    assert rmap.suppressed(AHEAD_XY, np.array([0.0])).tolist() == [True]  # 1.06 >= 1.0
    # A node behind the robot was never looked at.
    assert rmap.suppressed(np.array([[0.2, 1.525]]), np.array([0.0])).tolist() == [False]


def test_high_confidence_detections_are_exempt():
    rmap = exploration_map(exempt_min_score=0.8)
    view = cast(np.zeros(GEOMETRY.shape, dtype=np.int8))
    rmap.update(view, steps=3)
    both = np.repeat(AHEAD_XY, 3, axis=0)
    # Same place, relevance 1.06: suppressed at 0.79, republished at 0.80 and above.
    assert rmap.suppressed(both, np.array([0.79, 0.8, 0.95])).tolist() == [True, False, False]


def test_a_map_that_does_not_suppress_still_accumulates():
    rmap = exploration_map(suppress=False)
    rmap.update(cast(np.zeros(GEOMETRY.shape, dtype=np.int8)), steps=3)
    assert rmap.values()[AHEAD] == pytest.approx(1.059972, rel=1e-5)
    assert rmap.suppressed(AHEAD_XY, np.array([0.0])).tolist() == [False]


def test_occluded_cells_accumulate_nothing():
    grid = np.zeros(GEOMETRY.shape, dtype=np.int8)
    grid[20:40, 15] = 100
    rmap = exploration_map()
    rmap.update(cast(grid), steps=5)
    assert rmap.values()[AHEAD] == 0.0
    assert rmap.values()[30, 15] > 0.0  # the wall itself


def test_query_radius_takes_the_maximum_nearby():
    rmap = exploration_map(query_radius_m=0.45)
    rmap.update(cast(np.zeros(GEOMETRY.shape, dtype=np.int8)), steps=1)
    # 0.45 m from AHEAD lies (30, 11), 0.05 m from the robot: 0.5 * exp(-0.0025 / 0.72) = 0.498266.
    assert rmap.lookup(AHEAD_XY)[0] == pytest.approx(0.498266, rel=1e-5)


def test_updates_run_at_a_fixed_rate_of_sim_time():
    rmap = exploration_map()  # 10 Hz
    assert rmap.due_steps(0.0) == 1  # next due at 0.1
    assert rmap.due_steps(0.05) == 0
    assert rmap.due_steps(0.1) == 1  # next due at 0.2
    assert rmap.due_steps(0.45) == 3  # 0.2, 0.3, 0.4 fell due; next at 0.5
    assert rmap.due_steps(100.0) == 10  # at most one second's worth at once


def test_decay_and_clamp_release_a_region_in_bounded_time():
    memory = CoordinatorConfig().relevance.memory  # increment 0.03, decay 0.999, clamp 2.0
    rmap = RelevanceMap("memory", memory.model_copy(update={"query_radius_m": 0.0}))
    rmap.set_geometry(GEOMETRY)
    rmap.update(cast(np.zeros(GEOMETRY.shape, dtype=np.int8)), steps=500)
    assert rmap.values()[AHEAD] == pytest.approx(2.0)
    away = cast(np.zeros(GEOMETRY.shape, dtype=np.int8), (0.525, 1.525, math.pi))
    rmap.update(away, steps=1)
    assert rmap.values()[AHEAD] == pytest.approx(2.0 * 0.999)
    rmap.reset()
    assert rmap.values().max() == 0.0

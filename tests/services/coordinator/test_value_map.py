"""Algorithm 4 (eqs. 13 to 15) and the value map queries (algorithm 2, eqs. 35 and 36), by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.common.geometry.grid import GridGeometry
from sage.services.coordinator.config import ValueMapConfig
from sage.services.coordinator.value_map import ValueMap, angular_confidence, fused_confidence, fused_value
from sage.services.coordinator.visibility import VisibilityCaster

RES = 0.1
GEOMETRY = GridGeometry(40, 40, RES, 0.0, 0.0)
CASTER = VisibilityCaster(RES, 10.0)
# The camera sits in the centre of cell (row 20, col 5) looking along +x.
CAM = (0.55, 2.05)
A = (20, 15)  # 10 cells straight ahead: bearing 0
B = (25, 15)  # 5 up, 10 ahead: bearing atan2(5, 10) = 0.46365 rad (26.6 deg, inside the 39.5 deg half FOV)


def value_map(gain: float = 0.5, n_channels: int = 1, max_range_m: float = 10.0) -> ValueMap:
    vm = ValueMap(ValueMapConfig(update_gain=gain, max_range_m=max_range_m), 79.0)
    vm.set_geometry(GEOMETRY)
    vm.reset(n_channels)
    return vm


def free_grid() -> np.ndarray:
    return np.zeros(GEOMETRY.shape, dtype=np.int8)


def test_eq13_angular_confidence():
    # sigma = (79 deg / 2) / 4 = 0.172351 rad; B: (0.46365 / 0.172351)^2 = 7.23681, exp(-3.61840) = 0.026825.
    sigma = 0.5 * math.radians(79.0) / 4.0
    assert angular_confidence(np.array([0.0, math.atan2(5, 10)]), sigma) == pytest.approx(
        [1.0, 0.0268254], rel=1e-5
    )
    assert angular_confidence(np.array([sigma]), sigma) == pytest.approx([math.exp(-0.5)])


def test_eq14_and_eq15_by_hand():
    # V = 0.2, C_obs = 0.5, s = 0.6, alpha = 0.1: V' = 0.2 + 0.1 * 0.5 * (0.6 - 0.2) = 0.22.
    assert fused_value(np.array([0.2]), np.array([0.5]), 0.6, 0.1) == pytest.approx([0.22])
    # C = 0.9, lambda = 0.999, C_obs = 0.5: C' = max(0.8991, 0.5) = 0.8991; with C_obs = 0.95: 0.95.
    assert fused_confidence(np.array([0.9, 0.9]), np.array([0.5, 0.95]), 0.999) == pytest.approx(
        [0.8991, 0.95]
    )


def test_one_cell_through_algorithm_4():
    vm = value_map(gain=0.5)
    grid = free_grid()
    vm.update(grid, CASTER, np.array([0.8]), *CAM, 0.0, observing=False)
    # Cell A, C_obs = 1: V1 = 0 + 0.5 * 1 * (0.8 - 0) = 0.4, C1 = max(1 * 0, 1) = 1.
    assert vm.values()[A] == pytest.approx(0.4)
    assert vm.confidence()[A] == pytest.approx(1.0)
    # Cell B, C_obs = 0.026825: V1 = 0.5 * 0.026825 * 0.8 = 0.010730, C1 = 0.026825.
    assert vm.values()[B] == pytest.approx(0.5 * 0.0268254 * 0.8, rel=1e-5)
    assert vm.confidence()[B] == pytest.approx(0.0268254, rel=1e-5)

    # Same pose again (no translation, so lambda = 1), s = 0.2: V2 = 0.4 + 0.5 * (0.2 - 0.4) = 0.3.
    vm.update(grid, CASTER, np.array([0.2]), *CAM, 0.0, observing=False)
    assert vm.values()[A] == pytest.approx(0.3)

    # Move 0.2 m forward (> delta_move = 0.05 m): first everything decays by lambda = 0.999, then
    # V3 = 0.3 * 0.999 + 0.5 * 1 * (0.2 - 0.2997) = 0.24985 and C3 = max(0.999 * 1, 1) = 1 at A.
    vm.update(grid, CASTER, np.array([0.2]), CAM[0] + 0.2, CAM[1], 0.0, observing=False)
    assert vm.values()[A] == pytest.approx(0.24985)
    assert vm.confidence()[A] == pytest.approx(1.0)

    # Turn around and move again: A is behind the camera now and only decays: 0.24985 * 0.999.
    vm.update(grid, CASTER, np.array([0.9]), CAM[0] + 0.4, CAM[1], math.pi, observing=False)
    assert vm.values()[A] == pytest.approx(0.24985 * 0.999)
    assert vm.confidence()[A] == pytest.approx(0.999)


def test_no_decay_while_observing():
    vm = value_map(gain=0.5)
    grid = free_grid()
    vm.update(grid, CASTER, np.array([0.8]), *CAM, 0.0, observing=False)
    # Moved, but observing (spinning): lambda = 1.0, and A is behind the camera, so it keeps 0.4.
    vm.update(grid, CASTER, np.array([0.8]), CAM[0] + 0.2, CAM[1], math.pi, observing=True)
    assert vm.values()[A] == pytest.approx(0.4)


def test_occluded_cells_are_not_updated():
    grid = free_grid()
    grid[15:26, 10] = 100  # a wall between the camera and A
    vm = value_map()
    vm.update(grid, CASTER, np.array([0.8]), *CAM, 0.0, observing=False)
    assert vm.confidence()[A] == 0.0 and vm.values()[A] == 0.0
    assert vm.confidence()[20, 10] == pytest.approx(1.0)  # the wall itself was seen
    assert vm.confidence()[20, 8] == pytest.approx(1.0)  # and the free cells before it


def test_similarity_is_clipped_and_channels_are_separate():
    vm = value_map(gain=1.0, n_channels=2)
    vm.update(free_grid(), CASTER, np.array([-0.3, 1.4]), *CAM, 0.0, observing=False)
    assert vm.values(0)[A] == pytest.approx(0.0)
    assert vm.values(1)[A] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="expected 2 similarity values"):
        vm.update(free_grid(), CASTER, np.array([0.3]), *CAM, 0.0, observing=False)


def hand_made_map() -> ValueMap:
    """Around cell (10, 10): centre 0.5, up 0.1, down 0.3, right 0.7, left never observed."""
    vm = value_map()
    assert vm._value is not None and vm._confidence is not None
    for (r, c), v in {(10, 10): 0.5, (11, 10): 0.1, (9, 10): 0.3, (10, 11): 0.7}.items():
        vm._value[0, r, c] = v
        vm._confidence[r, c] = 1.0
    vm._value[0, 10, 9] = 0.9  # a value without confidence is not an observation
    return vm


def test_algorithm_2_max_within_radius_and_observed_flag():
    vm = hand_made_map()
    centre = np.array([[1.05, 1.05], [3.05, 3.05]])  # centre of cell (10, 10); a point far away
    # r = 0.1 m covers the centre and its 4 neighbours: max of the observed ones is 0.7.
    score, observed = vm.max_score(centre, 0.1)
    assert score.tolist() == pytest.approx([0.7, 0.0])
    assert observed.tolist() == [True, False]


def test_eq35_eq36_mean_over_observed_cells():
    vm = hand_made_map()
    # (0.5 + 0.1 + 0.3 + 0.7) / 4 = 0.4; the unobserved left cell is not in the mean.
    assert vm.mean_value(np.array([[1.05, 1.05], [3.05, 3.05]]), 0.1).tolist() == pytest.approx([0.4, 0.0])


def test_decay_is_lazy_but_exact_over_many_steps():
    # 7000 decays (0.999 ** 7000 < 1e-3) force one renormalisation of the stored map on the way.
    vm = value_map(gain=0.5, max_range_m=1.1)  # a short range keeps the 7000 casts cheap; A is 1.0 m away
    grid = free_grid()
    vm.update(grid, CASTER, np.array([0.8]), *CAM, 0.0, observing=False)
    expected = 0.4
    for k in range(7000):
        # Alternate 0.06 m (> delta_move) while looking along +y, so that A is never seen again.
        vm.update(grid, CASTER, np.array([0.8]), 2.0 + 0.06 * (k % 2), 2.05, math.pi / 2, observing=False)
        expected *= 0.999
    assert vm.values()[A] == pytest.approx(expected, rel=1e-4)
    assert vm._scale > 1e-3

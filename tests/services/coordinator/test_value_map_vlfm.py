"""VLFM's value-map fusion (``value_map.fusion: vlfm``) on hand-worked cells.

VLFM (bdaiinstitute/vlfm, ``vlfm/mapping/value_map.py``): confidence cos^2 of the bearing scaled so the
FOV edge maps to pi/2, lifted to [0.25, 1]; a new confidence below 0.35 and below the stored one is
ignored; else value and confidence are confidence-weighted averages (or, with use_max_confidence, the
new pair replaces the stored one where the new confidence is higher).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.common.geometry.grid import GridGeometry
from sage.services.coordinator.config import ValueMapConfig
from sage.services.coordinator.value_map import ValueMap, vlfm_confidence, vlfm_fuse
from sage.services.coordinator.visibility import VisibilityCaster

RES = 0.1
GEOMETRY = GridGeometry(40, 40, RES, 0.0, 0.0)
CASTER = VisibilityCaster(RES, 10.0)
CAM = (0.55, 2.05)  # centre of cell (row 20, col 5)
A = (20, 15)  # 10 cells straight ahead of the camera at yaw 0
BEARING_B = math.atan2(5, 10)  # 0.46365 rad: where cell (25, 15) lies at yaw 0
HFOV_DEG = 79.0
# cos^2(0.463648 / (79 deg / 2) * pi / 2) = cos^2(1.056412) = 0.242063; 0.25 + 0.75 * 0.242063
C_B = 0.431547


def vlfm_map(use_max: bool = False) -> ValueMap:
    vm = ValueMap(ValueMapConfig(fusion="vlfm", vlfm_use_max_confidence=use_max), HFOV_DEG)
    vm.set_geometry(GEOMETRY)
    vm.reset(1)
    return vm


def observe(vm: ValueMap, score: float, yaw: float) -> None:
    vm.update(np.zeros(GEOMETRY.shape, dtype=np.int8), CASTER, np.array([score]), *CAM, yaw, observing=False)


def test_cos_squared_confidence_over_the_fov() -> None:
    hfov = math.radians(HFOV_DEG)
    got = vlfm_confidence(np.array([0.0, hfov / 4, -hfov / 2, BEARING_B]), hfov)
    assert got == pytest.approx([1.0, 0.25 + 0.75 * 0.5, 0.25, C_B], abs=1e-6)


def test_two_observations_of_one_cell_average_by_confidence() -> None:
    """Cell A seen at bearing 0 with s 0.3 (C 1), then at bearing 0.46365 with s 0.9 (C 0.431547):
    V = (1 * 0.3 + 0.431547 * 0.9) / 1.431547 = 0.480873, C = (1 + 0.431547^2) / 1.431547 = 0.828637."""
    vm = vlfm_map()
    observe(vm, 0.3, 0.0)
    assert (vm.values()[A], vm.confidence()[A]) == pytest.approx((0.3, 1.0))
    observe(vm, 0.9, BEARING_B)  # turned left: A now lies 0.46365 rad to the right
    assert vm.values()[A] == pytest.approx(0.480873, abs=1e-5)
    assert vm.confidence()[A] == pytest.approx(0.828637, abs=1e-5)


def test_max_confidence_switch_keeps_the_more_confident_pair() -> None:
    vm = vlfm_map(use_max=True)
    observe(vm, 0.3, BEARING_B)  # A at the lower confidence first
    assert (vm.values()[A], vm.confidence()[A]) == pytest.approx((0.3, C_B), abs=1e-5)
    observe(vm, 0.9, 0.0)  # more confident: replaces
    assert (vm.values()[A], vm.confidence()[A]) == pytest.approx((0.9, 1.0))
    observe(vm, 0.1, BEARING_B)  # less confident: ignored
    assert (vm.values()[A], vm.confidence()[A]) == pytest.approx((0.9, 1.0))


def test_weak_new_confidence_below_the_stored_one_is_ignored() -> None:
    value, conf = vlfm_fuse(
        np.array([[0.5, 0.5, 0.0]]),
        np.array([0.9, 0.2, 0.0]),
        np.array([0.3, 0.3, 0.3]),
        np.array([0.1]),
        False,
    )
    # 0.3 < 0.35 and < 0.9: ignored; 0.3 > 0.2: V = (0.2 * 0.5 + 0.3 * 0.1) / 0.5 = 0.26,
    # C = (0.04 + 0.09) / 0.5 = 0.26; an unseen cell takes the new pair
    assert value[0] == pytest.approx([0.5, 0.26, 0.1])
    assert conf == pytest.approx([0.9, 0.26, 0.3])


def test_value_tracks_the_score_not_the_viewing_time() -> None:
    """The issue's counter-example to eq. 14: s 0.24 seen 5 times against s 0.15 seen 50 times. VLFM's
    average keeps each cell at its score, so the better-scoring place ranks first."""
    few, many = vlfm_map(), vlfm_map()
    for _ in range(5):
        observe(few, 0.24, 0.0)
    for _ in range(50):
        observe(many, 0.15, 0.0)
    assert few.values()[A] == pytest.approx(0.24) and many.values()[A] == pytest.approx(0.15)


def test_median_pooling_ignores_unseen_cells() -> None:
    vm = vlfm_map()
    observe(vm, 0.4, 0.0)
    xy = np.array([[1.55, 2.05], [0.55, 0.25]])  # cell A; a cell behind the camera, never seen
    pooled, seen = vm.median_score(xy, 0.5)
    assert pooled == pytest.approx([0.4, 0.0]) and seen.tolist() == [True, False]

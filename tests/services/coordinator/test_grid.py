"""The coordinator's grid helpers: remapping, disks, line of sight and occupancy validation."""

from __future__ import annotations

import numpy as np
import pytest

from sage.common.geometry.grid import GridGeometry
from sage.services.coordinator.grid import (
    disk_cells,
    remap,
    segment_clear,
    validate_occupancy,
)


def test_remap_shifts_by_whole_cells_and_refuses_fractions():
    old = GridGeometry(3, 3, 1.0, 0.0, 0.0)
    new = GridGeometry(4, 5, 1.0, -2.0, -1.0)
    assert old.cell_shift_to(new) == (1, 2)
    a = np.arange(9, dtype=np.float32).reshape(3, 3)
    out = remap(a, old, new, -1.0)
    assert out.shape == (4, 5)
    assert np.array_equal(out[1:4, 2:5], a)
    assert (out[0] == -1).all()
    shifted = GridGeometry(3, 3, 1.0, 0.5, 0.0)
    assert old.cell_shift_to(shifted) is None
    assert (remap(a, old, shifted, 7.0) == 7.0).all()


def test_disk_cells_measure_from_the_point_and_clip_at_the_border():
    g = GridGeometry(10, 10, 1.0, 0.0, 0.0)
    rows, cols, valid, dist = disk_cells(g, np.array([[0.5, 0.5], [5.5, 5.5]]), 1.0)
    first = set(zip(rows[0][valid[0]].tolist(), cols[0][valid[0]].tolist(), strict=True))
    assert first == {(0, 0), (0, 1), (1, 0)}
    assert valid[1].sum() == 5
    assert dist[valid].max() <= 1.0 + 1e-9
    # However small the radius, the point's own cell counts.
    _, _, tiny, _ = disk_cells(g, np.array([[5.9, 5.9]]), 0.01)
    assert tiny.sum() == 1


def test_disk_cells_without_distances_decide_every_cell_as_with_them():
    g = GridGeometry(200, 200, 0.05, 0.0, 0.0)
    rng = np.random.default_rng(0)
    # random points, points on the lattice where many cell centres lie exactly at the radius, and points
    # on cell corners and edges (the farthest a point gets from its cell's centre: the ring's bounds)
    lattice = 0.05 * rng.integers(0, 200, (50, 2))
    points = np.concatenate(
        [rng.uniform(-0.2, 10.2, size=(300, 2)), 0.025 + lattice, lattice, lattice + np.array([0.025, 0.0])]
    )
    for radius in (0.01, 0.035, 0.05, 0.3, 0.37, 0.5, 1.0):
        rows, cols, valid, _ = disk_cells(g, points, radius)
        fast = disk_cells(g, points, radius, distances=False)
        assert np.array_equal(fast[0], rows) and np.array_equal(fast[1], cols)
        assert np.array_equal(fast[2], valid) and fast[3].size == 0


def test_segment_clear_and_the_ignored_end():
    g = GridGeometry(10, 10, 1.0, 0.0, 0.0)
    occ = np.zeros((10, 10), dtype=np.int8)
    occ[5, 5] = 100
    start = np.array([[0.5, 5.5], [0.5, 0.5]])
    end = np.array([[9.5, 5.5], [9.5, 0.5]])
    assert segment_clear(occ, g, start, end).tolist() == [False, True]
    # The last 0.6 m before the end point (an object standing in its own occupied cell) are not checked.
    assert segment_clear(occ, g, start[:1], np.array([[5.5, 5.5]]), ignore_end_m=0.6).tolist() == [True]


def test_occupancy_validation_names_the_problem():
    with pytest.raises(ValueError, match="2D int8"):
        validate_occupancy(np.zeros((3, 3, 1), dtype=np.int8))
    with pytest.raises(ValueError, match=r"found \[-5, 50\]"):
        validate_occupancy(np.array([[0, 50], [-5, 100]], dtype=np.int8))
    validate_occupancy(np.array([[0, -1], [100, 0]], dtype=np.int8))

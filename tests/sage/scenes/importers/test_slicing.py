"""Slicing surfaces in the height band, filling solids' insides, merging cells into wall boxes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.common.geometry.grid import GridGeometry
from sage.scenes.importers.slicing import band_occupancy, fill_cavities, merge_cells, rectangle_walls
from sage.scenes.importers.surfaces import box_surface
from sage.scenes.importers.transforms import pose_matrix
from sage.services.sim.geometry import rasterize, wall_solid

GREY = (0.5, 0.5, 0.5)


def grid(lo: tuple[float, float], hi: tuple[float, float]) -> GridGeometry:
    return GridGeometry.covering(lo, hi, 0.05, margin_m=0.05)


def test_a_box_wall_marks_exactly_its_outline_cells() -> None:
    # 2 m x 0.2 m wall, 2.5 m tall, centred at (1, 0): x in [0, 2], y in [-0.1, 0.1]; faces on cell boundaries
    wall = box_surface((2.0, 0.2, 2.5), GREY).transformed(pose_matrix(1.0, 0.0, 1.25))
    g = grid((-0.5, -0.5), (2.5, 0.5))
    mask = band_occupancy(g, [wall], 0.05, 1.0)
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    assert g.cell_center(rows[0], 0)[1] == pytest.approx(-0.075) and g.cell_center(rows[-1], 0)[
        1
    ] == pytest.approx(0.075)
    assert g.cell_center(0, cols[0])[0] == pytest.approx(0.025) and g.cell_center(0, cols[-1])[
        0
    ] == pytest.approx(1.975)
    # the band slices the four side faces: the outline of 40 x 4 cells is 2 * 40 + 2 * 2 cells; the
    # inside is an enclosed pocket two cells wide, which filling turns solid
    assert mask.sum() == 84
    solid = fill_cavities(mask, max_width_cells=10)
    assert solid.sum() == 40 * 4


def test_geometry_outside_the_band_is_not_an_obstacle() -> None:
    g = grid((-1, -1), (1, 1))
    floor = box_surface((2.0, 2.0, 0.02), GREY).transformed(pose_matrix(0, 0, 0.01))
    lamp_shade = box_surface((0.5, 0.5, 0.3), GREY).transformed(pose_matrix(0, 0, 1.6))
    table_top = box_surface((0.6, 0.4, 0.04), GREY).transformed(pose_matrix(0, 0, 0.74))
    assert not band_occupancy(g, [floor, lamp_shade], 0.05, 1.0).any()
    # a horizontal slab inside the band covers its whole footprint (12 x 8 cells)
    assert band_occupancy(g, [table_top], 0.05, 1.0).sum() == 12 * 8


def test_a_tilted_wall_like_1_5708_still_fills_whole_cells() -> None:
    # yaw 1.5708 is pi/2 to 4e-6 rad: over 2 m the faces wander by 1e-5 m, which the inset absorbs
    wall = box_surface((2.0, 0.1, 2.0), GREY).transformed(pose_matrix(0.0, 1.0, 1.0, 0, 0, 1.5708))
    g = grid((-0.5, -0.5), (0.5, 2.5))
    solid = fill_cavities(band_occupancy(g, [wall], 0.05, 1.0), 10)
    assert solid.sum() == 2 * 40


def test_rooms_are_not_filled() -> None:
    mask = np.zeros((40, 40), dtype=bool)
    mask[5, 5:35] = mask[34, 5:35] = mask[5:35, 5] = mask[5:35, 34] = True
    mask[20, 10:12] = mask[21, 10:12] = True
    assert (fill_cavities(mask, 10) == mask).all()


def test_merge_cells_covers_exactly_and_stays_thin() -> None:
    rng = np.random.default_rng(3)
    mask = rng.random((30, 50)) < 0.3
    mask[10:25, 5:45] = True
    rects = merge_cells(mask, max_short_side_cells=4)
    cover = np.zeros(mask.shape, dtype=int)
    for r0, r1, c0, c1 in rects:
        cover[r0:r1, c0:c1] += 1
        assert min(r1 - r0, c1 - c0) <= 4
    assert (cover == mask.astype(int)).all()


def test_merge_cells_makes_one_box_per_straight_wall() -> None:
    mask = np.zeros((60, 60), dtype=bool)
    mask[10:12, 5:55] = True  # a 2-cell-thick wall along x
    mask[20:58, 30:33] = True  # a 3-cell-thick wall along y
    assert sorted(merge_cells(mask, 40)) == [(10, 12, 5, 55), (20, 58, 30, 33)]
    with pytest.raises(ValueError, match="2D bool"):
        merge_cells(mask.astype(int), 4)


def test_rectangle_walls_rasterise_back_to_their_cells() -> None:
    mask = np.zeros((20, 30), dtype=bool)
    mask[2:4, 3:27] = True
    mask[4:18, 3:5] = True
    origin = (-1.0, 2.0)
    walls = rectangle_walls(merge_cells(mask, 40), origin, 0.05, 2.5)
    g = GridGeometry(*mask.shape, 0.05, *origin)
    assert (rasterize(g, [wall_solid(w) for w in walls], 0.0, 1.0) == mask).all()
    assert all(w.height_m == 2.5 for w in walls)


def test_rectangle_walls_follow_a_turned_map() -> None:
    # one cell run along the map's x axis, the map turned by 90°: the wall runs along world +y
    (wall,) = rectangle_walls([(0, 1, 0, 4)], (1.0, 1.0), 0.5, 2.0, yaw_rad=math.pi / 2)
    # local centre line from (0, 0.25) to (2, 0.25); turned: (-0.25, 0) to (-0.25, 2); shifted by (1, 1)
    assert wall.start_xy == pytest.approx((0.75, 1.0)) and wall.end_xy == pytest.approx((0.75, 3.0))
    assert wall.thickness_m == pytest.approx(0.5)


def test_band_must_be_ordered() -> None:
    with pytest.raises(ValueError, match="z_lo_m < z_hi_m"):
        band_occupancy(grid((0, 0), (1, 1)), [], 1.0, 0.5)

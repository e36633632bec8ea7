"""The one map grid: cell convention, covering a scene, centres, shifts between grids."""

from __future__ import annotations

import numpy as np
import pytest

from sage.common.geometry.grid import GridGeometry


def test_cells_and_centres_follow_the_architecture_convention() -> None:
    g = GridGeometry(10, 20, 0.5, -1.0, 2.0)
    assert g.to_cell(-1.0, 2.0) == (0, 0)
    assert g.to_cell(0.74, 2.26) == (0, 3)  # x: (0.74 + 1) / 0.5 = 3.48 -> col 3; y: 0.26 / 0.5 -> row 0
    assert g.cell_center(1, 3) == (-1.0 + 3.5 * 0.5, 2.0 + 1.5 * 0.5)
    assert not g.contains(10, 0) and g.contains(9, 19)
    assert g.shape == (10, 20) and g.origin_xy == (-1.0, 2.0)


def test_vectorised_cells_and_centres_agree_with_the_scalar_ones() -> None:
    g = GridGeometry(10, 20, 0.5, -1.0, 2.0)
    xy = np.array([[[-1.0, 2.0], [0.74, 2.26]], [[8.9, 6.9], [-2.0, 1.0]]])  # any leading shape
    rows, cols = g.to_cells(xy)
    assert rows.tolist() == [[0, 0], [9, -2]] and cols.tolist() == [[0, 3], [19, -2]]
    xs, ys = g.cell_centers(np.array([1, 9]), np.array([3, 19]))
    assert (xs[0], ys[0]) == g.cell_center(1, 3) and (xs[1], ys[1]) == g.cell_center(9, 19)
    gx, gy = g.centers()
    assert gx.shape == gy.shape == (10, 20)
    assert (gx[9, 19], gy[9, 19]) == g.cell_center(9, 19)


def test_covering_aligns_the_origin_to_the_cell_size() -> None:
    g = GridGeometry.covering((0.12, -0.33), (2.0, 1.0), 0.05, margin_m=0.5)
    # origin: floor((0.12 - 0.5) / 0.05) * 0.05 = -0.4, floor((-0.33 - 0.5) / 0.05) * 0.05 = -0.85
    assert (g.origin_x_m, g.origin_y_m) == (-0.4, -0.85)
    # extent: ceil((2.0 + 0.5 + 0.4) / 0.05) = 58 cols, ceil((1.0 + 0.5 + 0.85) / 0.05) = 47 rows
    assert g.shape == (47, 58)
    with pytest.raises(ValueError, match="resolution_m must be positive"):
        GridGeometry.covering((0.0, 0.0), (1.0, 1.0), 0.0, 0.0)


def test_grids_of_one_resolution_share_cell_boundaries() -> None:
    small = GridGeometry.covering((0.0, 0.0), (1.0, 1.0), 0.05, 0.2)
    large = GridGeometry.covering((-3.0, -1.0), (4.0, 2.0), 0.05, 0.2)
    # origins (-0.2, -0.2) and (-3.2, -1.2): one cell here is 20 rows up and 60 columns right there
    assert small.cell_shift_to(large) == (20, 60)
    assert small.cell_shift_to(GridGeometry(3, 3, 0.05, 0.01, 0.0)) is None  # a fraction of a cell
    assert small.cell_shift_to(GridGeometry(3, 3, 0.1, 0.0, 0.0)) is None  # another resolution


def test_geometry_rejects_nonsense() -> None:
    with pytest.raises(ValueError, match="at least one cell"):
        GridGeometry(0, 5, 0.05, 0.0, 0.0)
    with pytest.raises(ValueError, match="resolution_m"):
        GridGeometry(5, 5, -0.05, 0.0, 0.0)
    with pytest.raises(ValueError, match="origin"):
        GridGeometry(5, 5, 0.05, float("nan"), 0.0)

"""Which grid cells a camera at a planar pose can see: vectorised 2D ray casting on the occupancy grid.

The value map (algorithm 4, step b), the exploration map and the relevance maps all need "the cells inside
the field of view, up to a range, not hidden behind an occupied cell". Casting one ray per cell would be
slow in numpy and would leave holes far away; instead a caster precomputes, once per (resolution, range):

* every cell offset within the range, sorted by bearing, with its distance and angular bin, and
* one ray per angular bin (bins are one cell wide at the maximum range), sampled every half cell.

A cast then (1) finds the first occupied sample along each ray of the field of view with a cumulative
mask (``argmax`` over the ray axis), giving the free distance per bin, and (2) keeps every cell of the
sector that lies closer than the free distance of its bin, plus the occupied cells the rays hit. The work
is proportional to the sector's area and the number of rays, never to the whole grid.

Samples every half cell can still slip through the exact corner between two diagonal occupied cells; a
2D SLAM map's walls are at least one cell thick in practice, and such leaks are a cell wide.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sage.common.geometry.frames import wrap_angle
from sage.common.geometry.grid import OCCUPIED, GridGeometry


@dataclass(frozen=True)
class VisibleCells:
    """Cells seen by one cast: indices, distance from the sensor cell and bearing from the optical axis."""

    rows: np.ndarray
    cols: np.ndarray
    range_m: np.ndarray
    bearing_rad: np.ndarray

    @property
    def count(self) -> int:
        return int(self.rows.size)

    def bounding_box(self) -> tuple[int, int, int, int] | None:
        """(row_min, row_max, col_min, col_max), inclusive, or None when nothing is visible."""
        if self.rows.size == 0:
            return None
        return int(self.rows.min()), int(self.rows.max()), int(self.cols.min()), int(self.cols.max())


class VisibilityCaster:
    """Precomputed sector and ray tables for one grid resolution and maximum range."""

    def __init__(self, resolution_m: float, max_range_m: float) -> None:
        if resolution_m <= 0.0 or max_range_m <= 0.0:
            raise ValueError(
                f"resolution_m and max_range_m must be positive, got {resolution_m}, {max_range_m}"
            )
        self.resolution_m = float(resolution_m)
        self.max_range_m = float(max_range_m)
        radius_cells = math.ceil(max_range_m / resolution_m)
        self.n_bins = max(8, math.ceil(2.0 * math.pi * radius_cells))
        self.bin_width_rad = 2.0 * math.pi / self.n_bins

        dr, dc = np.mgrid[-radius_cells : radius_cells + 1, -radius_cells : radius_cells + 1]
        dist = np.hypot(dr, dc) * resolution_m
        keep = (dist <= max_range_m) & ((dr != 0) | (dc != 0))
        angle = np.arctan2(dr[keep], dc[keep])
        order = np.argsort(angle, kind="stable")
        self._cell_dr = dr[keep][order].astype(np.int32)
        self._cell_dc = dc[keep][order].astype(np.int32)
        self._cell_angle = angle[order]
        self._cell_range = dist[keep][order]
        self._cell_bin = self._bin_of(self._cell_angle)

        step_m = 0.5 * resolution_m
        n_samples = math.ceil(max_range_m / step_m)
        self._sample_range = (np.arange(n_samples) + 1.0) * step_m
        ray_angle = -math.pi + (np.arange(self.n_bins) + 0.5) * self.bin_width_rad
        along = self._sample_range[None, :] / resolution_m
        self._ray_dr = np.rint(along * np.sin(ray_angle)[:, None]).astype(np.int32)
        self._ray_dc = np.rint(along * np.cos(ray_angle)[:, None]).astype(np.int32)
        self._ray_own_cell = (self._ray_dr == 0) & (self._ray_dc == 0)

    def _bin_of(self, angle: np.ndarray) -> np.ndarray:
        return (np.floor((angle + math.pi) / self.bin_width_rad).astype(np.int64)) % self.n_bins

    def _sector(self, yaw_rad: float, hfov_rad: float) -> np.ndarray:
        """Indices (into the sorted cell table) of cells whose bearing lies inside the field of view."""
        n = self._cell_angle.size
        if hfov_rad >= 2.0 * math.pi - 1e-9:
            return np.arange(n)
        lo = float(wrap_angle(yaw_rad - 0.5 * hfov_rad))
        hi = float(wrap_angle(yaw_rad + 0.5 * hfov_rad))
        i_lo = int(np.searchsorted(self._cell_angle, lo, side="left"))
        i_hi = int(np.searchsorted(self._cell_angle, hi, side="right"))
        if lo <= hi:
            return np.arange(i_lo, i_hi)
        return np.concatenate([np.arange(i_lo, n), np.arange(0, i_hi)])

    def cast(
        self,
        occupancy: np.ndarray,
        geometry: GridGeometry,
        x_m: float,
        y_m: float,
        yaw_rad: float,
        hfov_rad: float,
        range_m: float,
    ) -> VisibleCells:
        """Cells visible from (x, y) looking along yaw, within hfov and range, stopping at occupied cells.

        The sensor's own cell is always included (range 0, bearing 0); rays end at the grid border.
        """
        if range_m > self.max_range_m + 1e-9:
            raise ValueError(f"range_m {range_m} exceeds this caster's max_range_m {self.max_range_m}")
        if abs(geometry.resolution_m - self.resolution_m) > 1e-12:
            raise ValueError(
                f"grid resolution {geometry.resolution_m} differs from caster resolution {self.resolution_m}"
            )
        row0, col0 = geometry.to_cell(x_m, y_m)
        if not geometry.contains(row0, col0):
            empty_i = np.zeros(0, dtype=np.int64)
            empty_f = np.zeros(0, dtype=np.float64)
            return VisibleCells(empty_i, empty_i, empty_f, empty_f)

        sector = self._sector(yaw_rad, hfov_rad)
        sector = sector[self._cell_range[sector] <= range_m]
        cell_bin = self._cell_bin[sector]

        # Rays: one per angular bin spanned by the sector, sampled up to the range.
        if sector.size:
            bins = np.unique(cell_bin) if hfov_rad >= math.pi else self._bin_span(yaw_rad, hfov_rad)
        else:
            bins = np.zeros(0, dtype=np.int64)
        n_s = int(np.searchsorted(self._sample_range, range_m, side="right"))
        ray_rows = row0 + self._ray_dr[bins, :n_s]
        ray_cols = col0 + self._ray_dc[bins, :n_s]
        inside = (ray_rows >= 0) & (ray_rows < geometry.rows) & (ray_cols >= 0) & (ray_cols < geometry.cols)
        occ = occupancy[np.clip(ray_rows, 0, geometry.rows - 1), np.clip(ray_cols, 0, geometry.cols - 1)]
        hit_occupied = (occ == OCCUPIED) & inside & ~self._ray_own_cell[bins, :n_s]
        blocked = hit_occupied | ~inside
        first = np.argmax(blocked, axis=1) if n_s else np.zeros(bins.size, dtype=np.int64)
        ray_index = np.arange(bins.size)
        stopped = blocked[ray_index, first] if n_s else np.zeros(bins.size, dtype=bool)
        free_range = np.full(bins.size, np.inf)
        free_range[stopped] = self._sample_range[first[stopped]]

        lut = np.full(self.n_bins, -1, dtype=np.int64)
        lut[bins] = ray_index
        rows = row0 + self._cell_dr[sector]
        cols = col0 + self._cell_dc[sector]
        keep = (rows >= 0) & (rows < geometry.rows) & (cols >= 0) & (cols < geometry.cols)
        ray_of_cell = lut[cell_bin]
        keep &= ray_of_cell >= 0
        keep &= self._cell_range[sector] < free_range[np.maximum(ray_of_cell, 0)]

        # The occupied cells the rays stopped at are seen too (unless the sector test kept them already).
        hit = stopped & hit_occupied[ray_index, first] if n_s else stopped
        hit_rows = ray_rows[ray_index[hit], first[hit]]
        hit_cols = ray_cols[ray_index[hit], first[hit]]
        if hit_rows.size:
            flat = np.unique(hit_rows.astype(np.int64) * geometry.cols + hit_cols)
            hit_rows, hit_cols = flat // geometry.cols, flat % geometry.cols
            h_dr, h_dc = hit_rows - row0, hit_cols - col0
            h_range = np.hypot(h_dr, h_dc) * self.resolution_m
            h_angle = np.arctan2(h_dr, h_dc)
            h_ray = lut[self._bin_of(h_angle)]
            already = (h_ray >= 0) & (h_range < free_range[np.maximum(h_ray, 0)]) & (h_range <= range_m)
            extra = ~already
            hit_rows, hit_cols, h_range, h_angle = (
                hit_rows[extra],
                hit_cols[extra],
                h_range[extra],
                h_angle[extra],
            )
        else:
            h_range = h_angle = np.zeros(0)

        rows_out = np.concatenate([[row0], rows[keep], hit_rows]).astype(np.int64)
        cols_out = np.concatenate([[col0], cols[keep], hit_cols]).astype(np.int64)
        range_out = np.concatenate([[0.0], self._cell_range[sector][keep], h_range])
        angle = np.concatenate([self._cell_angle[sector][keep], h_angle])
        bearing = np.concatenate([[0.0], wrap_angle(angle - yaw_rad)])
        return VisibleCells(rows_out, cols_out, range_out, bearing)

    def _bin_span(self, yaw_rad: float, hfov_rad: float) -> np.ndarray:
        """The contiguous (modulo n) run of angular bins covering a field of view narrower than pi."""
        lo = float(wrap_angle(yaw_rad - 0.5 * hfov_rad))
        first = int(self._bin_of(np.asarray(lo)))
        count = math.ceil(hfov_rad / self.bin_width_rad) + 2
        return (first + np.arange(count)) % self.n_bins

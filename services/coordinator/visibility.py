"""Which grid cells a camera at a planar pose can see: vectorised 2D ray casting on the occupancy grid.

The value map (algorithm 4, step b), the exploration map and the relevance maps all need "the cells inside
the field of view, up to a range, not hidden behind an occupied cell". Casting one ray per cell would be
slow in numpy and would leave holes far away; instead a caster precomputes, once per (resolution, range):

* every cell offset within the range, grouped by angular bin and sorted by distance within its bin, and
* one ray per angular bin (bins are one cell wide at the maximum range), sampled every half cell.

A cast then (1) finds the first blocked sample along each ray of the field of view (``argmax`` over the
ray axis of a padded copy of the grid, so no sample needs a bounds check), giving the free distance per
bin, and (2) keeps, per bin, the cells closer than its free distance (a prefix of the bin's run, counted
from a precomputed table) that lie in the field of view and range, plus the occupied cells the rays hit.
The work is proportional to the cells kept and the ray samples, never to the whole grid.

Every visible cell carries its *reach*: how far along a ray it was reached (its distance, or the distance
of the sample that hit it when that is nearer). The cells of a cast at range R whose reach is at most
r < R are exactly the cells of the same caster's cast at range r (:meth:`VisibleCells.within`), which
is what lets :class:`SharedVisibility` cast once per pose for every map.

Samples every half cell can still slip through the exact corner between two diagonal occupied cells; a
2D SLAM map's walls are at least one cell thick in practice, and such leaks are a cell wide.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from sage.common.geometry.frames import wrap_angle
from sage.common.geometry.grid import OCCUPIED, GridGeometry

_FREE_CODE, _OCCUPIED_CODE, _OUTSIDE_CODE = 0, 1, 2
_FIRST_CHUNK_SAMPLES = 64
"""Samples per ray read before the first check for rays still free (1.6 m at 5 cm cells: samples are half a cell apart)."""


@dataclass(frozen=True)
class VisibleCells:
    """Cells seen by one cast: indices, distance from the sensor cell, bearing from the optical axis and
    reach (module docstring). The first cell is the sensor's own; no cell appears twice."""

    rows: np.ndarray
    cols: np.ndarray
    range_m: np.ndarray
    bearing_rad: np.ndarray
    reach_m: np.ndarray

    @property
    def count(self) -> int:
        return int(self.rows.size)

    def bounding_box(self) -> tuple[int, int, int, int] | None:
        """(row_min, row_max, col_min, col_max), inclusive, or None when nothing is visible."""
        if self.rows.size == 0:
            return None
        return int(self.rows.min()), int(self.rows.max()), int(self.cols.min()), int(self.cols.max())

    def within(self, range_m: float, hfov_rad: float | None = None) -> VisibleCells:
        """The cells reached within ``range_m`` and, given ``hfov_rad``, with a bearing inside it.

        With the cast's own field of view (``hfov_rad`` None) this equals a cast to ``range_m`` by the
        same caster; a narrower ``hfov_rad`` also drops the occupied cells that rays just outside it hit.
        """
        keep = self.reach_m <= range_m
        if hfov_rad is not None:
            keep &= np.abs(self.bearing_rad) <= 0.5 * hfov_rad
        if keep.all():
            return self
        return VisibleCells(
            self.rows[keep], self.cols[keep], self.range_m[keep], self.bearing_rad[keep], self.reach_m[keep]
        )


class Caster(Protocol):
    """What the maps cast with: a :class:`VisibilityCaster`, or the world's :class:`SharedVisibility`."""

    def cast(
        self,
        occupancy: np.ndarray,
        geometry: GridGeometry,
        x_m: float,
        y_m: float,
        yaw_rad: float,
        hfov_rad: float,
        range_m: float,
    ) -> VisibleCells: ...


def _empty_cells() -> VisibleCells:
    empty_i = np.zeros(0, dtype=np.int64)
    empty_f = np.zeros(0, dtype=np.float64)
    return VisibleCells(empty_i, empty_i, empty_f, empty_f, empty_f)


class VisibilityCaster:
    """Precomputed cell and ray tables for one grid resolution and maximum range."""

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

        step_m = 0.5 * resolution_m
        n_samples = math.ceil(max_range_m / step_m)
        self._sample_range = (np.arange(n_samples) + 1.0) * step_m
        ray_angle = -math.pi + (np.arange(self.n_bins) + 0.5) * self.bin_width_rad
        along = self._sample_range[None, :] / resolution_m
        self._ray_dr = np.rint(along * np.sin(ray_angle)[:, None]).astype(np.int64)
        self._ray_dc = np.rint(along * np.cos(ray_angle)[:, None]).astype(np.int64)
        self._ray_own_cell = (self._ray_dr == 0) & (self._ray_dc == 0)
        # Grids are padded by this many "outside" cells, so that every ray sample indexes the padded grid.
        self._pad = int(max(np.abs(self._ray_dr).max(), np.abs(self._ray_dc).max(), radius_cells)) + 1

        dr, dc = np.mgrid[-radius_cells : radius_cells + 1, -radius_cells : radius_cells + 1]
        dist = np.hypot(dr, dc) * resolution_m
        keep = (dist <= max_range_m) & ((dr != 0) | (dc != 0))
        angle = np.arctan2(dr[keep], dc[keep])
        cell_bin = self._bin_of(angle)
        order = np.lexsort((dist[keep], cell_bin))  # by bin, then by distance within the bin
        self._cell_dr = dr[keep][order].astype(np.int64)
        self._cell_dc = dc[keep][order].astype(np.int64)
        self._cell_angle = angle[order]
        self._cell_range = dist[keep][order]
        self._cell_bin = cell_bin[order]
        self._bin_start = np.searchsorted(self._cell_bin, np.arange(self.n_bins), side="left")
        # _prefix[b, s]: how many cells of bin b lie closer than sample s (last column: all of the bin's).
        first_sample_beyond = np.searchsorted(self._sample_range, self._cell_range, side="right")
        counts = np.bincount(
            self._cell_bin * (n_samples + 1) + first_sample_beyond, minlength=self.n_bins * (n_samples + 1)
        ).reshape(self.n_bins, n_samples + 1)
        self._prefix = np.concatenate(
            [np.zeros((self.n_bins, 1), dtype=np.int64), np.cumsum(counts, axis=1)], axis=1
        )[:, 1:]
        # Table index of each cell offset within the pad (-1: not a cell of the table).
        side = 2 * self._pad + 1
        self._index_of_offset = np.full((side, side), -1, dtype=np.int64)
        self._index_of_offset[self._cell_dr + self._pad, self._cell_dc + self._pad] = np.arange(
            self._cell_dr.size
        )
        self._codes_of: tuple[np.ndarray, GridGeometry, np.ndarray] | None = None
        self._ray_flat_width = -1
        self._ray_flat = np.zeros((0, 0), dtype=np.int64)

    def _bin_of(self, angle: np.ndarray) -> np.ndarray:
        return (np.floor((angle + math.pi) / self.bin_width_rad).astype(np.int64)) % self.n_bins

    def _codes(self, occupancy: np.ndarray, geometry: GridGeometry) -> np.ndarray:
        """The grid as free (0) / occupied (1) codes inside a border of outside (2) cells, kept for reuse
        while the same occupancy array is cast again (the cache holds the array, so it cannot be freed)."""
        cached = self._codes_of
        if cached is not None and cached[0] is occupancy and cached[1] == geometry:
            return cached[2]
        p = self._pad
        codes = np.full((geometry.rows + 2 * p, geometry.cols + 2 * p), _OUTSIDE_CODE, dtype=np.int8)
        codes[p:-p, p:-p] = occupancy == OCCUPIED
        self._codes_of = (occupancy, geometry, codes)
        if codes.shape[1] != self._ray_flat_width:
            self._ray_flat_width = codes.shape[1]
            self._ray_flat = self._ray_dr * codes.shape[1] + self._ray_dc
        return codes

    def _in_sector(self, angle: np.ndarray, yaw_rad: float, hfov_rad: float) -> np.ndarray:
        """Which absolute angles lie inside the field of view (both edges included)."""
        if hfov_rad >= 2.0 * math.pi - 1e-9:
            return np.ones(angle.shape, dtype=bool)
        lo = float(wrap_angle(yaw_rad - 0.5 * hfov_rad))
        hi = float(wrap_angle(yaw_rad + 0.5 * hfov_rad))
        if lo <= hi:
            return (angle >= lo) & (angle <= hi)
        return (angle >= lo) | (angle <= hi)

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
        return self.cast_with_angles(occupancy, geometry, x_m, y_m, yaw_rad, hfov_rad, range_m)[0]

    def cast_with_angles(
        self,
        occupancy: np.ndarray,
        geometry: GridGeometry,
        x_m: float,
        y_m: float,
        yaw_rad: float,
        hfov_rad: float,
        range_m: float,
    ) -> tuple[VisibleCells, np.ndarray]:
        """:meth:`cast`, and the map-frame angle of every cell but the first (the sensor's own)."""
        if range_m > self.max_range_m + 1e-9:
            raise ValueError(f"range_m {range_m} exceeds this caster's max_range_m {self.max_range_m}")
        if abs(geometry.resolution_m - self.resolution_m) > 1e-12:
            raise ValueError(
                f"grid resolution {geometry.resolution_m} differs from caster resolution {self.resolution_m}"
            )
        row0, col0 = geometry.to_cell(x_m, y_m)
        if not geometry.contains(row0, col0):
            return _empty_cells(), np.zeros(0)
        codes = self._codes(occupancy, geometry)
        p, width = self._pad, codes.shape[1]
        centre = (row0 + p) * width + col0 + p

        # Rays: one per angular bin of the field of view (a margin of a bin or two), sampled up to the range.
        bins = self._bin_span(yaw_rad, hfov_rad)
        n_s = int(np.searchsorted(self._sample_range, range_m, side="right"))
        first, hit = self._first_blocked(codes.ravel(), centre, bins, n_s)  # cells closer are not occluded
        ray_index = np.arange(bins.size)

        # Cells: per bin, the prefix of its run (sorted by distance) closer than its ray's free distance.
        n_kept = self._prefix[bins, first]
        run_offset = np.cumsum(n_kept) - n_kept
        index = np.repeat(self._bin_start[bins] - run_offset, n_kept) + np.arange(int(n_kept.sum()))
        rows = row0 + self._cell_dr[index]
        cols = col0 + self._cell_dc[index]
        cell_range = self._cell_range[index]
        cell_angle = self._cell_angle[index]
        keep = (rows >= 0) & (rows < geometry.rows) & (cols >= 0) & (cols < geometry.cols)
        keep &= cell_range <= range_m
        keep &= self._in_sector(cell_angle, yaw_rad, hfov_rad)
        reach = cell_range.copy()

        # The occupied cells the rays stopped at are seen too, once each, at the nearest hitting sample;
        # one that is a kept cell already only lowers that cell's reach.
        hit_dr, hit_dc = self._ray_dr[bins[hit], first[hit]], self._ray_dc[bins[hit], first[hit]]
        hit_sample = self._sample_range[first[hit]]
        order = np.lexsort((hit_sample, hit_dr * (2 * p + 1) + hit_dc))
        hit_dr, hit_dc, hit_sample = hit_dr[order], hit_dc[order], hit_sample[order]
        new = np.ones(hit_dr.size, dtype=bool)
        new[1:] = (hit_dr[1:] != hit_dr[:-1]) | (hit_dc[1:] != hit_dc[:-1])
        hit_dr, hit_dc, hit_sample = hit_dr[new], hit_dc[new], hit_sample[new]
        table = self._index_of_offset[hit_dr + p, hit_dc + p]
        lut = np.full(self.n_bins, -1, dtype=np.int64)
        lut[bins] = ray_index
        hit_bin = self._cell_bin[np.maximum(table, 0)]
        ray_of = np.maximum(lut[hit_bin], 0)
        rank = table - self._bin_start[hit_bin]  # the hit cell's place in its bin's run
        position = run_offset[ray_of] + rank
        in_run = (table >= 0) & (lut[hit_bin] >= 0) & (rank < n_kept[ray_of])
        already = np.zeros(hit_dr.size, dtype=bool)
        already[in_run] = keep[position[in_run]]
        reach[position[already]] = np.minimum(reach[position[already]], hit_sample[already])
        extra = ~already
        hit_dr, hit_dc, hit_sample = hit_dr[extra], hit_dc[extra], hit_sample[extra]
        hit_range = np.hypot(hit_dr, hit_dc) * self.resolution_m
        hit_angle = np.arctan2(hit_dr, hit_dc).astype(np.float64)

        rows_out = np.concatenate([[row0], rows[keep], row0 + hit_dr]).astype(np.int64)
        cols_out = np.concatenate([[col0], cols[keep], col0 + hit_dc]).astype(np.int64)
        range_out = np.concatenate([[0.0], cell_range[keep], hit_range])
        reach_out = np.concatenate([[0.0], reach[keep], hit_sample])
        angle = np.concatenate([cell_angle[keep], hit_angle])
        bearing = np.concatenate([[0.0], wrap_angle(angle - yaw_rad)])
        return VisibleCells(rows_out, cols_out, range_out, bearing, reach_out), angle

    def _first_blocked(
        self, codes: np.ndarray, centre: int, bins: np.ndarray, n_s: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per ray of ``bins``: its first sample that is not free (``n_s`` if none) and whether that
        sample is an occupied cell (not the grid's border).

        The samples are read in chunks that double in length, and only the rays still free go on to the
        next chunk: indoors most rays stop at a wall within a few metres, so most of the range is never
        read. The answer is the same as reading every sample at once.
        """
        first = np.full(bins.size, n_s, dtype=np.int64)
        hit = np.zeros(bins.size, dtype=bool)
        own_occupied = codes[centre] == _OCCUPIED_CODE  # the sensor's own cell never blocks
        active = np.arange(bins.size)
        start, length = 0, _FIRST_CHUNK_SAMPLES
        while active.size and start < n_s:
            stop = min(n_s, start + length)
            ray_bins = bins[active]
            ray_codes = codes[centre + self._ray_flat[ray_bins, start:stop]]
            blocked = ray_codes != _FREE_CODE
            if own_occupied:
                blocked &= ~self._ray_own_cell[ray_bins, start:stop]
            at = np.argmax(blocked, axis=1)
            rows = np.arange(active.size)
            stopped = blocked[rows, at]
            done = active[stopped]
            first[done] = start + at[stopped]
            hit[done] = ray_codes[rows[stopped], at[stopped]] == _OCCUPIED_CODE
            active = active[~stopped]
            start, length = stop, 2 * length
        return first, hit

    def _bin_span(self, yaw_rad: float, hfov_rad: float) -> np.ndarray:
        """The contiguous (modulo n) run of angular bins covering the field of view, a bin or two more."""
        count = math.ceil(hfov_rad / self.bin_width_rad) + 2
        if count >= self.n_bins:
            return np.arange(self.n_bins)
        lo = float(wrap_angle(yaw_rad - 0.5 * hfov_rad))
        first = int(self._bin_of(np.asarray(lo)))
        return (first + np.arange(count)) % self.n_bins


@dataclass(frozen=True)
class _Cast:
    """One kept cast: what it was made on and from, its cells and their map-frame angles."""

    occupancy: np.ndarray
    geometry: GridGeometry
    cell: tuple[int, int]
    yaw_rad: float
    cells: VisibleCells
    angle_rad: np.ndarray


class SharedVisibility:
    """One visibility cast per pose for every map that needs one (the value, exploration and relevance
    maps): the longest range and the widest field of view of all of them, filtered per map.

    :meth:`cast` has :meth:`VisibilityCaster.cast`'s signature. It casts only when no recent cast was made
    on the same occupancy array, from the same cell, with a heading within ``yaw_tolerance_rad`` (a camera
    pose computed from the base pose differs from it in the last bits); otherwise it filters that cast
    with :meth:`VisibleCells.within`, bearings recomputed for the heading asked for. Since cells carry their
    reach, a shorter range gives exactly the cells a cast to that range would (same rays); a narrower field
    of view also loses the occupied cells hit only by the rays just outside it, which the maps filtering by
    bearing drop anyway. The last ``capacity`` casts are kept: the exploration map casts the poses recorded
    since the previous tick, which the value map cast when their similarity samples arrived.
    """

    def __init__(
        self,
        resolution_m: float,
        max_range_m: float,
        hfov_rad: float,
        capacity: int = 4,
        yaw_tolerance_rad: float = 1e-9,
    ) -> None:
        if not 0.0 < hfov_rad <= 2.0 * math.pi + 1e-9:
            raise ValueError(f"hfov_rad must be in (0, 2 pi], got {hfov_rad}")
        if capacity < 1:
            raise ValueError(f"capacity must be at least 1, got {capacity}")
        self.caster = VisibilityCaster(resolution_m, max_range_m)
        self.hfov_rad = float(hfov_rad)
        self.capacity = capacity
        self.yaw_tolerance_rad = yaw_tolerance_rad
        self.casts = 0
        self.reuses = 0
        self._recent: list[_Cast] = []

    @property
    def resolution_m(self) -> float:
        return self.caster.resolution_m

    @property
    def max_range_m(self) -> float:
        return self.caster.max_range_m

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
        """The cells a map with this field of view and range sees from (x, y, yaw) (class docstring)."""
        if hfov_rad > self.hfov_rad + 1e-12:
            raise ValueError(f"hfov_rad {hfov_rad} exceeds the shared cast's {self.hfov_rad}")
        if range_m > self.max_range_m + 1e-9:
            raise ValueError(f"range_m {range_m} exceeds the shared cast's max_range_m {self.max_range_m}")
        entry = self._lookup(occupancy, geometry, geometry.to_cell(x_m, y_m), yaw_rad)
        if entry is None:
            cells, angle = self.caster.cast_with_angles(
                occupancy, geometry, x_m, y_m, yaw_rad, self.hfov_rad, self.max_range_m
            )
            entry = _Cast(occupancy, geometry, geometry.to_cell(x_m, y_m), float(yaw_rad), cells, angle)
            self._recent = [entry, *self._recent[: self.capacity - 1]]
            self.casts += 1
        else:
            self.reuses += 1
        cells = entry.cells
        if yaw_rad != entry.yaw_rad and cells.count:
            bearing = np.concatenate([[0.0], wrap_angle(entry.angle_rad - yaw_rad)])
            cells = replace(cells, bearing_rad=bearing)
        return cells.within(range_m, None if hfov_rad >= self.hfov_rad - 1e-12 else hfov_rad)

    def _lookup(
        self, occupancy: np.ndarray, geometry: GridGeometry, cell: tuple[int, int], yaw_rad: float
    ) -> _Cast | None:
        for entry in self._recent:
            if (
                entry.occupancy is occupancy
                and entry.cell == cell
                and entry.geometry == geometry
                and abs(float(wrap_angle(yaw_rad - entry.yaw_rad))) <= self.yaw_tolerance_rad
            ):
                return entry
        return None

"""Frontier extraction, clustering and temporal id matching (thesis algorithm 1, eq. 10).

Runs on the inflated exploration map. Frontier cells are recomputed only where the map changed, and so
are clusters: only those that touch a changed cell are labelled again. All per-cell work is vectorised;
loops run over clusters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from sage.common.geometry.grid import FREE, UNKNOWN, GridGeometry

from .config import FrontierConfig
from .grid import Box, union_boxes

_EIGHT_CONNECTED = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True)
class Frontier:
    """A frontier cluster: its id (stable over time), centroid in the map frame and size in cells."""

    frontier_id: int
    x_m: float
    y_m: float
    size_cells: int


def frontier_mask(grid: np.ndarray) -> np.ndarray:
    """Algorithm 1, lines 4 to 6: free cells with at least one unknown 4-neighbour.

    Cells beyond the array's border do not count as unknown (the grid is the whole world).
    """
    unknown = grid == UNKNOWN
    near_unknown = np.zeros_like(unknown)
    near_unknown[1:, :] |= unknown[:-1, :]
    near_unknown[:-1, :] |= unknown[1:, :]
    near_unknown[:, 1:] |= unknown[:, :-1]
    near_unknown[:, :-1] |= unknown[:, 1:]
    return (grid == FREE) & near_unknown


@dataclass(frozen=True)
class Cluster:
    """One 8-connected cluster of frontier cells, in grid indices: the bounding box of its cells, their
    number, the sums of their row and column indices (integers, exact in float64) and the flat index of
    its first cell in raster order (clusters are listed in that order)."""

    box: Box
    size: int
    sum_rows: float
    sum_cols: float
    first_cell: int


def label_clusters(
    mask: np.ndarray, row0: int, col0: int, grid_cols: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[Cluster]]:
    """Algorithm 1, lines 7 and 8: the 8-connected clusters of a window of the frontier mask whose cell
    (0, 0) is grid cell (row0, col0).

    Returns the grid rows and cols of the window's frontier cells (in raster order), the cluster of
    each (k for the k-th cluster, counted from 1) and the clusters, computed for all at once: sums by
    ``bincount``, first cells and boxes from the cells sorted by cluster. Only ``label`` and one
    ``flatnonzero`` read the whole window; everything else reads the frontier cells.
    """
    labels, n = ndimage.label(mask, structure=_EIGHT_CONNECTED)
    flat = np.flatnonzero(mask)  # raster order; several times faster than np.nonzero on a 2D window
    rows, cols = np.divmod(flat, mask.shape[1])
    lab = labels.reshape(-1)[flat]
    rows += row0
    cols += col0
    if n == 0:
        return rows, cols, lab, []
    sizes = np.bincount(lab, minlength=n + 1)[1:]
    sum_rows = np.bincount(lab, weights=rows, minlength=n + 1)[1:]
    sum_cols = np.bincount(lab, weights=cols, minlength=n + 1)[1:]
    order = np.argsort(lab, kind="stable")  # by cluster, each in raster order
    by_rows, by_cols = rows[order], cols[order]
    starts = np.cumsum(sizes) - sizes
    ends = starts + sizes - 1
    col_min = np.minimum.reduceat(by_cols, starts)
    col_max = np.maximum.reduceat(by_cols, starts)
    boxes = np.stack([by_rows[starts], by_rows[ends], col_min, col_max], axis=1).tolist()
    firsts = (by_rows[starts] * grid_cols + by_cols[starts]).tolist()
    clusters = [
        Cluster((r0, r1, c0, c1), size, sum_r, sum_c, first)
        for (r0, r1, c0, c1), size, sum_r, sum_c, first in zip(
            boxes, sizes.tolist(), sum_rows.tolist(), sum_cols.tolist(), firsts, strict=True
        )
    ]
    return rows, cols, lab, clusters


def match_ids(
    new_xy: np.ndarray, old_xy: np.ndarray, old_ids: np.ndarray, max_distance_m: float, next_id: int
) -> tuple[np.ndarray, int]:
    """Algorithm 1, lines 13 to 17: each centroid takes the id of the closest old centroid within range.

    Matching is greedy on distance and one-to-one, so two new clusters (a frontier that split) cannot
    both inherit one id; unmatched centroids get fresh ids counting up from ``next_id``.
    """
    ids = np.full(new_xy.shape[0], -1, dtype=np.int64)
    if new_xy.shape[0] and old_xy.shape[0]:
        dist = np.hypot(new_xy[:, None, 0] - old_xy[None, :, 0], new_xy[:, None, 1] - old_xy[None, :, 1])
        pairs = np.argwhere(dist <= max_distance_m)
        order = np.argsort(dist[pairs[:, 0], pairs[:, 1]], kind="stable")
        taken_old: set[int] = set()
        for i, j in pairs[order]:
            if ids[i] < 0 and int(j) not in taken_old:
                ids[i] = old_ids[j]
                taken_old.add(int(j))
    for i in np.flatnonzero(ids < 0):
        ids[i] = next_id
        next_id += 1
    return ids, next_id


class FrontierTracker:
    """The frontier cells of the task, their clusters, and cluster ids kept over time.

    The frontier mask is kept for the whole grid and recomputed only in the boxes where the inflated
    exploration map may have changed (:meth:`refresh`), and so are its clusters: a cluster with no cell
    next to a changed cell cannot have changed, so only the clusters that touch the box are labelled
    again, with the box's new frontier cells. Per tick the cost follows the newly seen area and the
    clusters along it, not the whole explored map.
    """

    def __init__(self, config: FrontierConfig) -> None:
        self.config = config
        self.frontiers: list[Frontier] = []
        self.mask: np.ndarray | None = None
        self._labels: np.ndarray | None = None
        """Which cluster each cell of the mask belongs to (a key of ``_clusters``; 0 for none). Keys are
        not reused within a task: a few per tick, far from int32's limit."""
        self._clusters: dict[int, Cluster] = {}
        self._next_label = 1
        self._next_id = 1

    def reset(self) -> None:
        """Forget frontiers, ids, clusters and the mask (start of a new task)."""
        self.frontiers = []
        self._next_id = 1
        self._forget_cells()

    def set_geometry(self, geometry: GridGeometry) -> None:
        """A new grid geometry: the mask starts empty and must be refreshed over the explored area."""
        if self.mask is None or self.mask.shape != geometry.shape:
            self.mask = np.zeros(geometry.shape, dtype=bool)
            self._labels = np.zeros(geometry.shape, dtype=np.int32)
        self._forget_cells()

    def _forget_cells(self) -> None:
        if self.mask is not None and self._labels is not None:
            self.mask[:] = False
            self._labels[:] = 0
        self._clusters = {}
        self._next_label = 1

    def refresh(self, inflated_window: np.ndarray, row0: int, col0: int, out: Box) -> None:
        """Algorithm 1, lines 4 to 8, for the cells of box ``out`` (grid indices, inclusive).

        ``inflated_window`` is the inflated exploration map over a window whose cell (0, 0) is grid cell
        (row0, col0); it must contain ``out`` and its 4-neighbours that lie inside the grid.
        """
        assert self.mask is not None
        r0, r1, c0, c1 = out
        cells = frontier_mask(inflated_window)
        self.mask[r0 : r1 + 1, c0 : c1 + 1] = cells[r0 - row0 : r1 + 1 - row0, c0 - col0 : c1 + 1 - col0]
        self._relabel(out)

    def _relabel(self, out: Box) -> None:
        """Label again every cell of the clusters that have a cell in ``out`` or next to it, together with
        the frontier cells of ``out`` and its one-cell border. Another cluster touches neither those cells
        nor ``out``: had it touched one of the clusters, it would have been part of it."""
        assert self.mask is not None and self._labels is not None
        n_rows, n_cols = self.mask.shape
        n0, n1 = max(0, out[0] - 1), min(n_rows - 1, out[1] + 1)
        m0, m1 = max(0, out[2] - 1), min(n_cols - 1, out[3] + 1)
        near_labels = self._labels[n0 : n1 + 1, m0 : m1 + 1]
        touched = np.unique(near_labels[near_labels > 0])  # frontier cells are few: sort only theirs
        box: Box = (n0, n1, m0, m1)
        for label in touched.tolist():
            box = union_boxes(box, self._clusters.pop(label).box) or box
        r0, r1, c0, c1 = box
        rows, cols = np.divmod(np.flatnonzero(self.mask[r0 : r1 + 1, c0 : c1 + 1]), c1 + 1 - c0)
        rows += r0
        cols += c0
        redo = np.isin(self._labels[rows, cols], touched) | (
            (rows >= n0) & (rows <= n1) & (cols >= m0) & (cols <= m1)
        )
        near_labels[:] = 0  # in place: the near window's cells are relabelled or no frontier any more
        self._labels[rows[redo], cols[redo]] = 0
        cells = np.zeros((r1 + 1 - r0, c1 + 1 - c0), dtype=bool)
        cells[rows[redo] - r0, cols[redo] - c0] = True
        new_rows, new_cols, new_labels, clusters = label_clusters(cells, r0, c0, n_cols)
        self._labels[new_rows, new_cols] = new_labels + (self._next_label - 1)
        for k, cluster in enumerate(clusters):
            self._clusters[self._next_label + k] = cluster
        self._next_label += len(clusters)

    def cluster(self, geometry: GridGeometry) -> list[Frontier]:
        """Algorithm 1, lines 9 to 17: the clusters within size limits, their centroids (eq. 10, the
        mean of the cells' row and column indices) and ids."""
        kept = sorted(
            (
                c
                for c in self._clusters.values()
                if self.config.min_cluster_cells <= c.size <= self.config.max_cluster_cells
            ),
            key=lambda c: c.first_cell,
        )
        sizes = np.array([c.size for c in kept], dtype=np.int64)
        centroid_rows = np.array([c.sum_rows for c in kept]) / sizes
        centroid_cols = np.array([c.sum_cols for c in kept]) / sizes
        xs, ys = geometry.cell_centers(centroid_rows, centroid_cols)
        new_xy = np.stack([xs, ys], axis=1).reshape(-1, 2)
        old_xy = np.array([(f.x_m, f.y_m) for f in self.frontiers]).reshape(-1, 2)
        old_ids = np.array([f.frontier_id for f in self.frontiers], dtype=np.int64)
        ids, self._next_id = match_ids(new_xy, old_xy, old_ids, self.config.match_distance_m, self._next_id)
        self.frontiers = [
            Frontier(int(i), float(x), float(y), int(s))
            for i, (x, y), s in zip(ids, new_xy, sizes, strict=True)
        ]
        return self.frontiers

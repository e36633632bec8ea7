"""Frontier extraction, clustering and temporal id matching (thesis algorithm 1, eq. 10).

Runs on the inflated exploration map. Frontier cells are recomputed only where the map changed, and
clusters are labelled only inside the bounding box of the cells seen in this task (outside it everything
is unknown, so no frontier can lie there). All per-cell work is vectorised; loops run over clusters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from sage.common.geometry.grid import FREE, UNKNOWN, GridGeometry

from .config import FrontierConfig
from .grid import Box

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


def cluster_centroids(mask: np.ndarray, min_cells: int, max_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Algorithm 1, lines 7 to 12: 8-connected clusters within size limits and their centroids (eq. 10).

    Eq. 10, c = (1/|P|) sum of p over P, is the arithmetic mean of the cells' (row, col) indices, computed
    for all clusters at once with ``bincount``. Returns (K, 2) fractional (row, col) centroids and sizes.
    """
    labels, n = ndimage.label(mask, structure=_EIGHT_CONNECTED)
    if n == 0:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    flat = np.flatnonzero(mask)  # the labelled cells, in the order np.nonzero(labels) gives them
    rows, cols = np.divmod(flat, mask.shape[1])
    lab = labels.reshape(-1)[flat]
    sizes = np.bincount(lab, minlength=n + 1)
    sum_r = np.bincount(lab, weights=rows, minlength=n + 1)
    sum_c = np.bincount(lab, weights=cols, minlength=n + 1)
    keep = np.flatnonzero((sizes >= min_cells) & (sizes <= max_cells))
    keep = keep[keep > 0]
    centroids = np.stack([sum_r[keep] / sizes[keep], sum_c[keep] / sizes[keep]], axis=1)
    return centroids, sizes[keep].astype(np.int64)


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
    exploration map may have changed (:meth:`refresh`); clustering (:meth:`cluster`) then labels the
    mask inside the explored bounding box. Per tick the cost follows the newly seen area plus one
    labelling pass, not the whole explored map.
    """

    def __init__(self, config: FrontierConfig) -> None:
        self.config = config
        self.frontiers: list[Frontier] = []
        self.mask: np.ndarray | None = None
        self._next_id = 1

    def reset(self) -> None:
        """Forget frontiers, ids and the mask (start of a new task)."""
        self.frontiers = []
        self._next_id = 1
        if self.mask is not None:
            self.mask[:] = False

    def set_geometry(self, geometry: GridGeometry) -> None:
        """A new grid geometry: the mask starts empty and must be refreshed over the explored area."""
        if self.mask is None or self.mask.shape != geometry.shape:
            self.mask = np.zeros(geometry.shape, dtype=bool)
        else:
            self.mask[:] = False

    def refresh(self, inflated_window: np.ndarray, row0: int, col0: int, out: Box) -> None:
        """Algorithm 1, lines 4 to 6, for the cells of box ``out`` (grid indices, inclusive).

        ``inflated_window`` is the inflated exploration map over a window whose cell (0, 0) is grid cell
        (row0, col0); it must contain ``out`` and its 4-neighbours that lie inside the grid.
        """
        assert self.mask is not None
        r0, r1, c0, c1 = out
        cells = frontier_mask(inflated_window)
        self.mask[r0 : r1 + 1, c0 : c1 + 1] = cells[r0 - row0 : r1 + 1 - row0, c0 - col0 : c1 + 1 - col0]

    def cluster(self, geometry: GridGeometry, window: Box | None) -> list[Frontier]:
        """Algorithm 1, lines 7 to 17: clusters of the mask inside ``window``, centroids (eq. 10), ids."""
        new_xy = np.zeros((0, 2))
        sizes = np.zeros(0, dtype=np.int64)
        if self.mask is not None and window is not None:
            r0, r1, c0, c1 = window
            centroids, sizes = cluster_centroids(
                self.mask[r0 : r1 + 1, c0 : c1 + 1],
                self.config.min_cluster_cells,
                self.config.max_cluster_cells,
            )
            xs, ys = geometry.cell_centers(centroids[:, 0] + r0, centroids[:, 1] + c0)
            new_xy = np.stack([xs, ys], axis=1).reshape(-1, 2)
        old_xy = np.array([(f.x_m, f.y_m) for f in self.frontiers]).reshape(-1, 2)
        old_ids = np.array([f.frontier_id for f in self.frontiers], dtype=np.int64)
        ids, self._next_id = match_ids(new_xy, old_xy, old_ids, self.config.match_distance_m, self._next_id)
        self.frontiers = [
            Frontier(int(i), float(x), float(y), int(s))
            for i, (x, y), s in zip(ids, new_xy, sizes, strict=True)
        ]
        return self.frontiers

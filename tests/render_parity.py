"""Parity of a camera backend with the ray caster: shares of agreeing pixels away from edges.

An *edge* pixel is one whose 3 x 3 neighbourhood in the reference image holds another instance id or
another surface (a crease or a jump of the depth, see :func:`edges`): there the pixel centre lies
within a pixel of a silhouette or a crease, where two exact renderers may pick different surfaces.
Every other pixel counts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from sage.services.sim.render import RenderedImages

DEPTH_TOLERANCE_M = 1e-3
MIN_SHARE = 0.99
CREASE_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Parity:
    """Shares of interior pixels whose depth is within 1 mm and whose id is equal (and of all pixels)."""

    depth_share: float
    ids_share: float
    edge_share: float
    rgb_mean_abs: float
    depth_share_all: float
    ids_share_all: float

    def holds(self) -> bool:
        return self.depth_share >= MIN_SHARE and self.ids_share >= MIN_SHARE


def edges(reference: RenderedImages) -> np.ndarray:
    """Pixels next to an id change or a crease or jump of the surface in the reference (boolean HxW).

    On a plane the inverse depth is affine in the pixel coordinates, so its second difference along a
    row or a column is zero but for rounding; where it is not, the three pixels span two surfaces.
    """
    ids = reference.instance_ids
    id_edge = ndimage.maximum_filter(ids, size=3) != ndimage.minimum_filter(ids, size=3)
    depth = reference.depth.astype(np.float64)
    inverse = np.where(depth > 0.0, 1.0 / np.where(depth > 0.0, depth, 1.0), 0.0)
    bent = np.zeros(depth.shape, dtype=bool)
    for axis in (0, 1):
        second = np.abs(np.diff(inverse, n=2, axis=axis))
        kink = second > CREASE_TOLERANCE * np.maximum(inverse, 1e-3).take(
            np.arange(1, depth.shape[axis] - 1), axis=axis
        )
        index = [slice(None), slice(None)]
        index[axis] = slice(1, -1)
        bent[tuple(index)] |= kink
    return id_edge | ndimage.binary_dilation(bent, structure=np.ones((3, 3), dtype=bool))


def parity(reference: RenderedImages, candidate: RenderedImages) -> Parity:
    """How closely ``candidate`` reproduces ``reference`` away from edges."""
    assert candidate.rgb.shape == reference.rgb.shape and candidate.rgb.dtype == reference.rgb.dtype
    assert candidate.depth.dtype == reference.depth.dtype
    assert candidate.instance_ids.dtype == reference.instance_ids.dtype
    interior = ~edges(reference)
    depth_ok = np.abs(candidate.depth.astype(np.float64) - reference.depth) <= DEPTH_TOLERANCE_M
    ids_ok = candidate.instance_ids == reference.instance_ids
    rgb_diff = np.abs(candidate.rgb.astype(np.int16) - reference.rgb)[interior]
    return Parity(
        depth_share=float(depth_ok[interior].mean()),
        ids_share=float(ids_ok[interior].mean()),
        edge_share=float(1.0 - interior.mean()),
        rgb_mean_abs=float(rgb_diff.mean()),
        depth_share_all=float(depth_ok.mean()),
        ids_share_all=float(ids_ok.mean()),
    )

"""Coloured triangle surfaces: the one geometry type every imported visual becomes.

A mesh file, a Collada node or an SDF primitive all turn into :class:`Surface` records (vertices,
triangles, one diffuse colour). Primitives are tessellated here in their own geometry frame, as SDF
defines them: a box centred on the origin, a cylinder along z centred on the origin, a sphere around
the origin, a plane through the origin facing its normal.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sage.scenes.importers.transforms import apply

Rgb = tuple[float, float, float]

CIRCLE_SEGMENTS = 24
SPHERE_RINGS = 12
PLANE_THICKNESS_M = 0.001
"""SDF planes have no thickness; they become boxes this thin."""


@dataclass(frozen=True)
class Surface:
    """Triangles of one colour: ``vertices`` N x 3 float64 metres, ``triangles`` M x 3 int64."""

    vertices: np.ndarray
    triangles: np.ndarray
    color_rgb: Rgb

    def __post_init__(self) -> None:
        v, t = self.vertices, self.triangles
        if v.ndim != 2 or v.shape[1] != 3 or not np.isfinite(v).all():
            raise ValueError(f"surface vertices must be a finite N x 3 array, got shape {v.shape}")
        if t.ndim != 2 or t.shape[1] != 3 or (t.size and (t.min() < 0 or t.max() >= len(v))):
            raise ValueError(
                f"surface triangles must be M x 3 indices into {len(v)} vertices, got shape {t.shape}"
            )
        if not all(0.0 <= c <= 1.0 for c in self.color_rgb):
            raise ValueError(f"colours are RGB in [0, 1], got {self.color_rgb}")

    def transformed(self, T: np.ndarray) -> Surface:
        """The surface mapped through a 4x4 transform (a reflection flips the triangles' winding)."""
        tris = self.triangles if np.linalg.det(T[:3, :3]) >= 0 else self.triangles[:, ::-1]
        return Surface(apply(T, self.vertices), np.ascontiguousarray(tris), self.color_rgb)

    def recolored(self, color_rgb: Rgb) -> Surface:
        return Surface(self.vertices, self.triangles, color_rgb)

    @property
    def area_m2(self) -> float:
        return float(triangle_areas(self.vertices, self.triangles).sum())


def triangle_areas(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area (m²) of each triangle."""
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


def merge(surfaces: Sequence[Surface], color_rgb: Rgb) -> Surface:
    """One surface of all the given ones' triangles, in one colour."""
    offsets = np.cumsum([0] + [len(s.vertices) for s in surfaces[:-1]])
    vertices = np.concatenate([s.vertices for s in surfaces])
    triangles = np.concatenate([s.triangles + o for s, o in zip(surfaces, offsets, strict=True)])
    return Surface(vertices, triangles, color_rgb)


def area_weighted_color(surfaces: Sequence[Surface]) -> Rgb:
    """Mean colour of surfaces weighted by their area (plain mean if they have none)."""
    areas = np.array([s.area_m2 for s in surfaces])
    colors = np.array([s.color_rgb for s in surfaces])
    weights = areas if areas.sum() > 0 else np.ones(len(surfaces))
    mean = (colors * weights[:, None]).sum(axis=0) / weights.sum()
    return (float(mean[0]), float(mean[1]), float(mean[2]))


def box_surface(size_m: tuple[float, float, float], color_rgb: Rgb) -> Surface:
    """A box of ``size_m`` centred on the origin, outward-facing."""
    hx, hy, hz = (s / 2.0 for s in size_m)
    corners = np.array([[sx * hx, sy * hy, sz * hz] for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)])
    faces = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    triangles = np.array([t for a, b, c, d in faces for t in ((a, b, c), (a, c, d))], dtype=np.int64)
    return Surface(corners, triangles, color_rgb)


def cylinder_surface(radius_m: float, length_m: float, color_rgb: Rgb) -> Surface:
    """A cylinder along z centred on the origin (SDF's convention), outward-facing."""
    angles = np.linspace(0.0, 2.0 * math.pi, CIRCLE_SEGMENTS, endpoint=False)
    ring = np.column_stack([np.cos(angles), np.sin(angles)]) * radius_m
    n = CIRCLE_SEGMENTS
    half = length_m / 2.0
    vertices = np.vstack(
        [
            np.column_stack([ring, np.full(n, -half)]),
            np.column_stack([ring, np.full(n, half)]),
            [[0, 0, -half], [0, 0, half]],
        ]
    )
    i = np.arange(n)
    j = (i + 1) % n
    sides = np.concatenate([np.stack([i, j, n + j], 1), np.stack([i, n + j, n + i], 1)])
    caps = np.concatenate(
        [np.stack([np.full(n, 2 * n), j, i], 1), np.stack([np.full(n, 2 * n + 1), n + i, n + j], 1)]
    )
    return Surface(vertices, np.concatenate([sides, caps]).astype(np.int64), color_rgb)


def sphere_surface(radius_m: float, color_rgb: Rgb) -> Surface:
    """A UV sphere around the origin with poles on z, outward-facing."""
    rings, segments = SPHERE_RINGS, CIRCLE_SEGMENTS
    theta = np.linspace(0.0, math.pi, rings + 1)[1:-1]
    phi = np.linspace(0.0, 2.0 * math.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    body = np.column_stack(
        [(np.sin(t) * np.cos(p)).ravel(), (np.sin(t) * np.sin(p)).ravel(), np.cos(t).ravel()]
    )
    vertices = np.vstack([[[0, 0, 1]], body, [[0, 0, -1]]]) * radius_m
    south = len(vertices) - 1
    tris = []
    for s in range(segments):
        s2 = (s + 1) % segments
        tris.append((0, 1 + s, 1 + s2))
        for r in range(rings - 2):
            a, b = 1 + r * segments + s, 1 + r * segments + s2
            c, d = a + segments, b + segments
            tris.extend([(a, c, d), (a, d, b)])
        last = 1 + (rings - 2) * segments
        tris.append((south, last + s2, last + s))
    return Surface(vertices, np.asarray(tris, dtype=np.int64), color_rgb)


def plane_surface(size_m: tuple[float, float], normal: tuple[float, float, float], color_rgb: Rgb) -> Surface:
    """An SDF plane: a thin box of ``size_m`` through the origin, its top facing ``normal``."""
    n = np.asarray(normal, dtype=np.float64)
    length = float(np.linalg.norm(n))
    if not math.isfinite(length) or length < 1e-9:
        raise ValueError(f"a plane's normal must be a non-zero vector, got {normal}")
    T = np.eye(4)
    T[:3, :3] = rotation_from_z(n / length)
    T[:3, 3] = -(n / length) * PLANE_THICKNESS_M / 2.0
    return box_surface((size_m[0], size_m[1], PLANE_THICKNESS_M), color_rgb).transformed(T)


def rotation_from_z(direction: np.ndarray) -> np.ndarray:
    """The smallest rotation taking +z onto the unit vector ``direction`` (Rodrigues' formula)."""
    v = np.cross([0.0, 0.0, 1.0], direction)
    c = float(direction[2])
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)

"""Fixtures for the importer tests: a fake text encoder and writers of small worlds, models and meshes."""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest

from sage.scenes.categories import CATEGORIES
from sage.scenes.importers.config import ImportConfig
from sage.scenes.importers.labels import CategoryLabeler

DIM = 384


class FakeEncoder:
    """Unit vectors: each category name its own axis, listed phrases near a category, the rest far away.

    ``near`` maps a phrase to (category, cosine similarity); every other phrase gets an axis of its own
    (from a CRC of its text), so it is orthogonal to every category.
    """

    def __init__(self, categories: Sequence[str], near: dict[str, tuple[str, float]] | None = None) -> None:
        self.axis = {c: k for k, c in enumerate(categories)}
        self.near = near or {}
        self.calls: list[list[str]] = []

    def _vector(self, text: str) -> np.ndarray:
        v = np.zeros(DIM, dtype=np.float32)
        if text in self.axis:
            v[self.axis[text]] = 1.0
            return v
        spare = len(self.axis) + zlib.crc32(text.encode()) % (DIM - len(self.axis))
        if text in self.near:
            category, similarity = self.near[text]
            v[self.axis[category]] = similarity
            v[spare] = np.sqrt(1.0 - similarity**2)
        else:
            v[spare] = 1.0
        return v

    def encode(self, texts: Sequence[str]) -> np.ndarray:
        self.calls.append(list(texts))
        return np.stack([self._vector(t) for t in texts]) if texts else np.zeros((0, DIM), np.float32)


@pytest.fixture
def labeler() -> CategoryLabeler:
    """The labeller over the simulator's categories with a fake encoder ("chesterfield" is near sofa)."""
    encoder = FakeEncoder(list(CATEGORIES), {"chesterfield": ("sofa", 0.8), "gizmo": ("lamp", 0.3)})
    return CategoryLabeler(list(CATEGORIES), encoder, ImportConfig().similarity_floor)


def write_obj(
    path: Path, vertices: np.ndarray, triangles: np.ndarray, kd: tuple[float, float, float] | None = None
) -> None:
    """A Wavefront OBJ written by hand (with an .mtl giving its diffuse colour if ``kd`` is set)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = []
    if kd is not None:
        path.with_suffix(".mtl").write_text(f"newmtl paint\nKd {kd[0]} {kd[1]} {kd[2]}\n")
        lines += [f"mtllib {path.with_suffix('.mtl').name}", "usemtl paint"]
    lines += [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in triangles]
    path.write_text("\n".join(lines) + "\n")


def write_stl(path: Path, vertices: np.ndarray, triangles: np.ndarray) -> None:
    """A binary STL written with Open3D."""
    import open3d as o3d

    path.parent.mkdir(parents=True, exist_ok=True)
    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(triangles.astype(np.int32))
    )
    mesh.compute_triangle_normals()
    assert o3d.io.write_triangle_mesh(path, mesh)


def unit_box() -> tuple[np.ndarray, np.ndarray]:
    """A 1 m cube with its bottom centre at the origin (x, y in [-0.5, 0.5], z in [0, 1])."""
    from sage.scenes.importers.surfaces import box_surface

    box = box_surface((1.0, 1.0, 1.0), (0.5, 0.5, 0.5))
    return box.vertices + np.array([0.0, 0.0, 0.5]), box.triangles


def write_model(
    directory: Path, name: str, body: str, sdf_file: str = "model.sdf", version: str = "1.6"
) -> Path:
    """A model folder ``directory/name`` with a model.config naming ``sdf_file``; returns the folder."""
    folder = directory / name
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "model.config").write_text(
        f'<?xml version="1.0"?>\n<model><name>{name}</name><sdf version="{version}">{sdf_file}</sdf></model>\n'
    )
    (folder / sdf_file).write_text(f'<?xml version="1.0"?>\n<sdf version="{version}">{body}</sdf>\n')
    return folder


def write_world(path: Path, body: str, version: str = "1.7", name: str = "test_world") -> Path:
    path.write_text(
        f'<?xml version="1.0"?>\n<sdf version="{version}"><world name="{name}">{body}</world></sdf>\n'
    )
    return path


@pytest.fixture
def obj_writer() -> Callable[..., None]:
    return write_obj


@pytest.fixture
def stl_writer() -> Callable[..., None]:
    return write_stl


@pytest.fixture
def model_writer() -> Callable[..., Path]:
    return write_model


@pytest.fixture
def world_writer() -> Callable[..., Path]:
    return write_world


@pytest.fixture
def box_mesh() -> tuple[np.ndarray, np.ndarray]:
    return unit_box()

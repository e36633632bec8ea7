"""Mesh files as coloured surfaces: Collada through :mod:`.collada`, the rest through Open3D.

``.obj``, ``.stl``, ``.ply``, ``.off``, ``.gltf`` and ``.glb`` are read by Open3D's
``read_triangle_model`` (which keeps an OBJ's ``.mtl`` colours and textures); formats without
materials (STL, PLY, OFF) come out in Gazebo's default grey. A texture counts by its mean colour.
Each file is read once per import however many visuals use it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sage.scenes.importers.collada import ColladaError, parse_collada
from sage.scenes.importers.materials import DEFAULT_COLOR_RGB, image_mean_color, read_texture_color
from sage.scenes.importers.problems import ProblemLog
from sage.scenes.importers.surfaces import Rgb, Surface

OPEN3D_FORMATS = (".obj", ".stl", ".ply", ".off", ".gltf", ".glb")
WITHOUT_MATERIALS = (".stl", ".ply", ".off")
SUPPORTED_FORMATS = (".dae", *OPEN3D_FORMATS)


class MeshReadError(ValueError):
    """A mesh file that cannot be read; the message says why."""


@dataclass(frozen=True)
class _Piece:
    surface: Surface
    names: tuple[str, ...]


@dataclass
class MeshLoader:
    """Reads mesh files into surfaces in the file's own frame (metres), with a cache per file."""

    problems: ProblemLog
    _cache: dict[Path, list[_Piece]] = field(default_factory=dict)

    def load(self, path: Path, submesh: str | None = None, center: bool = False) -> list[Surface]:
        """Surfaces of a mesh file, or of its submesh (by node or geometry name), optionally centred.

        Raises :class:`MeshReadError` for a file that is missing, of an unknown format, unreadable,
        or without triangles (or without the named submesh).
        """
        path = path.resolve()
        if path not in self._cache:
            self._cache[path] = self._read(path)
        pieces = self._cache[path]
        if submesh is not None:
            pieces = [p for p in pieces if submesh in p.names]
            if not pieces:
                raise MeshReadError(f"{path} has no submesh named {submesh!r}")
        surfaces = [p.surface for p in pieces]
        if center and surfaces:
            points = np.concatenate([s.vertices for s in surfaces])
            T = np.eye(4)
            T[:3, 3] = -(points.min(axis=0) + points.max(axis=0)) / 2.0
            surfaces = [s.transformed(T) for s in surfaces]
        return surfaces

    def _read(self, path: Path) -> list[_Piece]:
        suffix = path.suffix.lower()
        if suffix not in SUPPORTED_FORMATS:
            raise MeshReadError(
                f"{path} has format {suffix or '(none)'}; supported: {', '.join(SUPPORTED_FORMATS)}"
            )
        if not path.is_file():
            raise MeshReadError(f"mesh file {path} does not exist")
        pieces = self._read_collada(path) if suffix == ".dae" else self._read_open3d(path, suffix)
        pieces = [p for p in pieces if len(p.surface.triangles)]
        if not pieces:
            raise MeshReadError(f"{path} holds no triangles (or is not a valid {suffix} file)")
        return pieces

    def _read_collada(self, path: Path) -> list[_Piece]:
        try:
            document = parse_collada(path.read_bytes())
        except (OSError, ColladaError) as exc:
            raise MeshReadError(f"cannot read Collada file {path}: {exc}") from exc
        for skipped in document.skipped:
            self.problems.warning(str(path), skipped, "left out")
        pieces = []
        for piece in document.pieces:
            color = piece.color_rgb
            if piece.texture is not None:
                color = self._texture_color(path, piece.texture)
            surface = Surface(
                piece.vertices, piece.triangles, color if color is not None else DEFAULT_COLOR_RGB
            )
            pieces.append(_Piece(surface, piece.names))
        return pieces

    def _texture_color(self, mesh_path: Path, texture: str) -> Rgb:
        """Mean colour of a Collada texture, found where Gazebo looks: as written, beside the mesh,
        or in the model's ``materials/textures`` folder."""
        name = Path(texture).name
        folder = mesh_path.parent
        for candidate in (folder / texture, folder / name, folder.parent / "materials" / "textures" / name):
            if candidate.is_file():
                try:
                    return read_texture_color(candidate)
                except OSError as exc:
                    self.problems.warning(
                        str(mesh_path), f"texture {texture!r}", f"cannot be read ({exc}); grey used"
                    )
                    return DEFAULT_COLOR_RGB
        self.problems.warning(str(mesh_path), f"texture {texture!r}", "not found beside the mesh; grey used")
        return DEFAULT_COLOR_RGB

    @staticmethod
    def _read_open3d(path: Path, suffix: str) -> list[_Piece]:
        import open3d as o3d

        # Open3D 0.20's stub lists only the print_progress overload of read_triangle_model
        model = o3d.io.read_triangle_model(str(path))  # type: ignore[arg-type]
        pieces = []
        for info in model.meshes:
            mesh = info.mesh
            vertices = np.asarray(mesh.vertices, dtype=np.float64)
            triangles = np.asarray(mesh.triangles, dtype=np.int64)
            if not np.isfinite(vertices).all():
                raise MeshReadError(f"{path} has non-finite vertices")
            color = DEFAULT_COLOR_RGB
            if suffix not in WITHOUT_MATERIALS and 0 <= info.material_idx < len(model.materials):
                color = _open3d_material_color(model.materials[info.material_idx])
            pieces.append(_Piece(Surface(vertices, triangles, color), (info.mesh_name,)))
        return pieces


def _open3d_material_color(material: object) -> Rgb:
    image = getattr(material, "albedo_img", None)
    if image is not None:
        pixels = np.asarray(image)
        if pixels.ndim == 3 and pixels.shape[2] in (3, 4) and pixels.dtype == np.uint8:
            if pixels.shape[2] == 3:
                pixels = np.concatenate([pixels, np.full((*pixels.shape[:2], 1), 255, np.uint8)], axis=2)
            return image_mean_color(pixels)
    base = np.clip(
        np.asarray(getattr(material, "base_color", (0.7, 0.7, 0.7, 1.0)), dtype=np.float64)[:3], 0.0, 1.0
    )
    return (float(base[0]), float(base[1]), float(base[2]))

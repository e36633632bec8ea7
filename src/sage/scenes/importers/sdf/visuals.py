"""The ``<visual>``s of a link as surfaces: primitives, meshes and their colours.

Only visual geometry is read: the simulator's renderer, lidar and ground truth all work on what
is visible, so ``<collision>``s and the other non-geometry children of a link are passed over.
Geometry that cannot be read is an error for that visual only; the rest of the link is still read.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from sage.scenes.importers.materials import DEFAULT_COLOR_RGB
from sage.scenes.importers.meshes import MeshLoader, MeshReadError
from sage.scenes.importers.problems import ProblemLog
from sage.scenes.importers.sdf.colors import MaterialColors
from sage.scenes.importers.sdf.elements import numbers, report_unknown
from sage.scenes.importers.sdf.frames import Scope, visual_pose
from sage.scenes.importers.sdf.tree import ImportedVisual
from sage.scenes.importers.sdf.uris import ModelLocator
from sage.scenes.importers.surfaces import (
    Rgb,
    box_surface,
    cylinder_surface,
    plane_surface,
    sphere_surface,
)
from sage.scenes.importers.transforms import scale_matrix

_LINK_SKIPPED = {
    "inertial", "collision", "sensor", "projector", "audio_sink", "audio_source", "battery", "light",
    "particle_emitter", "gravity", "enable_wind", "self_collide", "kinematic", "must_be_base_link",
    "velocity_decay", "enable_gravity",
}  # fmt: skip
_VISUAL_SKIPPED = {"cast_shadows", "laser_retro", "transparency", "meta", "plugin", "visibility_flags"}


class VisualReader:
    """Turns a link's visuals into :class:`ImportedVisual`s; meshes are loaded (and cached) once per file."""

    def __init__(self, locator: ModelLocator, problems: ProblemLog) -> None:
        self.locator = locator
        self.problems = problems
        self.meshes = MeshLoader(problems)
        self.colors = MaterialColors(locator, problems)

    def visuals(
        self, link: ET.Element, scope: Scope, T_link: np.ndarray, file: Path, element: str
    ) -> list[ImportedVisual]:
        """The readable visuals of a ``<link>`` whose frame is ``T_link``, in document order."""
        visuals = []
        for child in link:
            if child.tag in _LINK_SKIPPED or child.tag == "pose":
                continue
            if child.tag != "visual":
                report_unknown(self.problems, file, f"{element}/{child.tag}", child.tag)
                continue
            path = f"{element}/visual[{child.get('name', '')}]"
            for sub in child:
                if sub.tag not in {"pose", "geometry", "material", *_VISUAL_SKIPPED}:
                    report_unknown(self.problems, file, f"{path}/{sub.tag}", sub.tag)
            try:
                T_visual = visual_pose(child, scope, T_link)
            except ValueError as exc:
                self.problems.error(str(file), f"{path}/pose", str(exc))
                continue
            visual = self._geometry(child, T_visual, file, path)
            if visual is not None:
                visuals.append(visual)
        return visuals

    def _geometry(
        self, visual: ET.Element, T_visual: np.ndarray, file: Path, element: str
    ) -> ImportedVisual | None:
        geometry = visual.find("geometry")
        if geometry is None or len(geometry) == 0:
            self.problems.error(str(file), element, "a <visual> needs a <geometry>")
            return None
        shape = geometry[0]
        path = f"{element}/geometry/{shape.tag}"
        color = self.colors.color(visual.find("material"), file, f"{element}/material")
        try:
            if shape.tag == "empty":
                return None
            if shape.tag == "box":
                size = numbers(shape.findtext("size"), 3, "box <size>", positive=True)
                surface = box_surface((size[0], size[1], size[2]), color or DEFAULT_COLOR_RGB)
                return ImportedVisual(path, T_visual, "box", size, (surface,))
            if shape.tag == "cylinder":
                radius = numbers(shape.findtext("radius"), 1, "cylinder <radius>", positive=True)[0]
                length = numbers(shape.findtext("length"), 1, "cylinder <length>", positive=True)[0]
                surface = cylinder_surface(radius, length, color or DEFAULT_COLOR_RGB)
                return ImportedVisual(path, T_visual, "cylinder", (radius, length), (surface,))
            if shape.tag == "sphere":
                radius = numbers(shape.findtext("radius"), 1, "sphere <radius>", positive=True)[0]
                surface = sphere_surface(radius, color or DEFAULT_COLOR_RGB)
                return ImportedVisual(path, T_visual, "sphere", (radius,), (surface,))
            if shape.tag == "plane":
                size = numbers(shape.findtext("size") or "1 1", 2, "plane <size>", positive=True)
                normal = numbers(shape.findtext("normal") or "0 0 1", 3, "plane <normal>")
                surface = plane_surface(
                    (size[0], size[1]), (normal[0], normal[1], normal[2]), color or DEFAULT_COLOR_RGB
                )
                return ImportedVisual(path, T_visual, "plane", size, (surface,))
            if shape.tag == "mesh":
                return self._mesh(shape, T_visual, color, file, path)
        except (ValueError, MeshReadError) as exc:
            self.problems.error(str(file), path, str(exc))
            return None
        report_unknown(self.problems, file, path, shape.tag)
        return None

    def _mesh(
        self, mesh: ET.Element, T_visual: np.ndarray, color: Rgb | None, file: Path, element: str
    ) -> ImportedVisual:
        uri = (mesh.findtext("uri") or "").strip()
        if not uri:
            raise ValueError("a <mesh> needs a <uri>")
        target = self.locator.resolve_uri(uri, file)
        if target is None:
            raise MeshReadError(
                f"mesh {uri!r} cannot be found (model search path: {self.locator.search_path()})"
            )
        scale = numbers(mesh.findtext("scale") or "1 1 1", 3, "mesh <scale>")
        if any(s == 0.0 for s in scale):
            raise ValueError(f"mesh <scale> must not be zero, got {scale}")
        submesh = mesh.find("submesh")
        name = (submesh.findtext("name") or "").strip() if submesh is not None else None
        center = submesh is not None and (submesh.findtext("center") or "false").strip() in ("true", "1")
        surfaces = self.meshes.load(target, name or None, center)
        S = scale_matrix(*scale)
        surfaces = [s.transformed(S) for s in surfaces]
        if color is not None:
            surfaces = [s.recolored(color) for s in surfaces]
        return ImportedVisual(element, T_visual, "mesh", scale, tuple(surfaces))

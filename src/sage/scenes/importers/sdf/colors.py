"""The colour an SDF ``<material>`` gives a visual.

Tried in order: ``<diffuse>``, a PBR ``<albedo_map>``'s mean colour, a ``<script>`` material
(Gazebo's stock names or the model's OGRE scripts); None leaves the mesh's own materials, then
Gazebo's default grey, to the caller. A colour that cannot be found is a warning, not an error:
the geometry is still right.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from sage.scenes.importers.materials import (
    GAZEBO_MATERIALS,
    find_script_material,
    parse_color,
    read_texture_color,
)
from sage.scenes.importers.problems import ProblemLog
from sage.scenes.importers.sdf.uris import ModelLocator
from sage.scenes.importers.surfaces import Rgb

_MATERIAL_KNOWN = {
    "ambient", "diffuse", "specular", "emissive", "script", "shader", "lighting", "double_sided", "pbr",
    "render_order",
}  # fmt: skip


class MaterialColors:
    """Reads ``<material>`` elements; textures and scripts are found through the model locator."""

    def __init__(self, locator: ModelLocator, problems: ProblemLog) -> None:
        self.locator = locator
        self.problems = problems

    def color(self, material: ET.Element | None, file: Path, element: str) -> Rgb | None:
        """The colour an SDF ``<material>`` gives (see the module docstring for the order)."""
        if material is None:
            return None
        for child in material:
            if child.tag not in _MATERIAL_KNOWN:
                self.problems.warning(
                    str(file), f"{element}/{child.tag}", f"unknown element <{child.tag}> ignored"
                )
        diffuse = parse_color(material.findtext("diffuse"))
        if diffuse is not None:
            return diffuse
        for workflow in ("metal", "specular"):
            albedo = (material.findtext(f"pbr/{workflow}/albedo_map") or "").strip()
            if albedo:
                return self._texture(albedo, [file.parent], file, f"{element}/pbr/{workflow}/albedo_map")
        script = material.find("script")
        if script is not None:
            return self._script_color(script, file, f"{element}/script")
        return None

    def _script_color(self, script: ET.Element, file: Path, element: str) -> Rgb | None:
        name = (script.findtext("name") or "").strip()
        if name in GAZEBO_MATERIALS:
            return GAZEBO_MATERIALS[name]
        folders = [
            p
            for u in script.findall("uri")
            for p in [self.locator.resolve_uri(u.text or "", file)]
            if p is not None and p.exists()
        ]
        found = find_script_material(folders, name) if name else None
        if found is None:
            self.problems.warning(
                str(file), element, f"material script {name!r} not found; the mesh's own colours are used"
            )
            return None
        material, folder = found
        if material.texture is not None:
            return self._texture(
                material.texture, [folder, folder.parent / "textures", *folders], file, element
            )
        return material.diffuse_rgb

    def _texture(self, texture: str, folders: list[Path], file: Path, element: str) -> Rgb | None:
        candidate = self.locator.resolve_uri(texture, file) if "://" in texture else None
        candidates = [candidate] if candidate is not None else [f / texture for f in folders]
        for path in candidates:
            if path.is_file():
                try:
                    return read_texture_color(path)
                except OSError as exc:
                    self.problems.warning(str(file), element, f"texture {path} cannot be read: {exc}")
                    return None
        self.problems.warning(str(file), element, f"texture {texture!r} not found")
        return None

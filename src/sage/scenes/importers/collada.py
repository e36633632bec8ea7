"""A Collada (.dae) reader: triangles, node transforms, units, up axis and diffuse colours.

Open3D 0.20 (the CPU wheel) reads no Collada at all, and Gazebo worlds are full of it, so this reads
the part of Collada 1.4/1.5 that static scenery uses, as the specification says:

* ids are looked up **per library**: ``<instance_visual_scene>`` among ``<library_visual_scenes>``,
  ``<instance_node>`` among nodes, ``<instance_geometry>`` among geometries, materials, effects and
  images each among their own, a mesh's sources inside the mesh first. Exporters write the same id
  on elements of different kinds (3ds Max through FBX names a ``<node>`` like its
  ``<visual_scene>``), which a single id table would resolve to the wrong element;
* ``<library_geometries>``: ``<mesh>`` with ``<triangles>``, ``<polylist>``, ``<polygons>``,
  ``<trifans>`` and ``<tristrips>`` (polygons fan-triangulated); ``<lines>`` have no surface and
  are left out;
* ``<library_visual_scenes>``: the scene's node tree with ``<matrix>``, ``<translate>``,
  ``<rotate>`` and ``<scale>`` composed in document order, ``<instance_node>`` and
  ``<instance_geometry>`` with its material bindings;
* ``<asset><unit meter>``: everything is scaled to metres. ``<asset><up_axis>`` is read into
  :attr:`ColladaDocument.up_axis`; it turns the geometry to Z up only when asked
  (``apply_up_axis``), because Gazebo ignores it (gazebo-classic issue 1305) and a world
  written for Gazebo already compensates in its poses;
* materials: the effect's diffuse ``<color>``, or its ``<texture>`` traced through the sampler and
  surface parameters to an image file.

Every error names the Collada element (its path with ids) and its line and column in the file.
Skinned controllers, ``<lookat>``, ``<skew>`` and polygon holes are not read; they are listed in
:attr:`ColladaDocument.skipped` so the importer can say so.
"""

from __future__ import annotations

import math
import urllib.parse
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Literal
from xml.parsers import expat

import numpy as np

from sage.scenes.importers.materials import parse_color
from sage.scenes.importers.surfaces import Rgb
from sage.scenes.importers.transforms import scale_matrix

PRIMITIVES = ("triangles", "polylist", "polygons", "trifans", "tristrips")
SHADERS = ("phong", "lambert", "blinn", "constant")
UpAxis = Literal["X_UP", "Y_UP", "Z_UP"]

TO_Z_UP: dict[str, np.ndarray] = {
    "X_UP": np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]]),
    "Y_UP": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
    "Z_UP": np.eye(3),
}
"""Rotations from each Collada up axis to Z up (X_UP: up +X, right -Y; Y_UP: up +Y, right +X)."""

LIBRARIES = {
    "visual_scene": "library_visual_scenes",
    "geometry": "library_geometries",
    "material": "library_materials",
    "effect": "library_effects",
    "image": "library_images",
}


class ColladaError(ValueError):
    """A document that is not Collada, or one whose geometry cannot be read."""


@dataclass(frozen=True)
class ColladaPiece:
    """Triangles of one geometry primitive in one node, in metres in the document's root frame.

    ``texture`` is the image file as written in the document (relative to the .dae file unless
    absolute); ``names`` are the node's and geometry's ids and names, which a Gazebo
    ``<submesh><name>`` may refer to.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    color_rgb: Rgb | None
    texture: str | None
    names: tuple[str, ...]


@dataclass
class ColladaDocument:
    pieces: list[ColladaPiece] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    up_axis: UpAxis = "Y_UP"
    """As the document says (Collada's default is Y_UP); applied only with ``apply_up_axis``."""

    @property
    def triangle_count(self) -> int:
        return sum(len(p.triangles) for p in self.pieces)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lowest and highest corner of every piece's vertices (metres)."""
        if not self.pieces:
            raise ValueError("the document has no triangles")
        points = np.vstack([p.vertices for p in self.pieces])
        return points.min(axis=0), points.max(axis=0)


def parse_collada(text: str | bytes, apply_up_axis: bool = False) -> ColladaDocument:
    """Read a Collada document's visible triangles (see the module docstring for what is read)."""
    root, positions = _parse_xml(text)
    if root.tag != "COLLADA":
        raise ColladaError(f"the root element is <{root.tag}>, not <COLLADA>")
    return _Reader(root, positions, apply_up_axis).read()


def _parse_xml(text: str | bytes) -> tuple[ET.Element, dict[int, tuple[int, int]]]:
    """The element tree with namespaces and prefixes dropped, and each element's line and column."""
    builder = ET.TreeBuilder()
    positions: dict[int, tuple[int, int]] = {}
    parser = expat.ParserCreate()
    parser.buffer_text = True

    def start(tag: str, attrs: dict[str, str]) -> None:
        element = builder.start(tag.rsplit(":", 1)[-1], attrs)
        positions[id(element)] = (parser.CurrentLineNumber, parser.CurrentColumnNumber + 1)

    parser.StartElementHandler = start
    parser.EndElementHandler = lambda tag: builder.end(tag.rsplit(":", 1)[-1])
    parser.CharacterDataHandler = builder.data
    try:
        parser.Parse(text, True)
    except expat.ExpatError as exc:
        raise ColladaError(
            f"not well-formed XML at line {exc.lineno}, column {exc.offset + 1}: "
            f"{expat.ErrorString(exc.code)}"
        ) from exc
    return builder.close(), positions


class _Reader:
    def __init__(self, root: ET.Element, positions: dict[int, tuple[int, int]], apply_up_axis: bool) -> None:
        self.root = root
        self.positions = positions
        self.parents = {id(child): parent for parent in root.iter() for child in parent}
        self.libraries = {
            tag: _first_by_id(root.iterfind(f"{library}/{tag}")) for tag, library in LIBRARIES.items()
        }
        self.nodes = _first_by_id(e for e in root.iter("node"))
        self.doc = ColladaDocument()
        unit = root.find("asset/unit")
        self.meter = self._number(unit, unit.get("meter", "1")) if unit is not None else 1.0
        if not math.isfinite(self.meter) or self.meter <= 0:
            raise self.error(unit, f"<unit meter> must be a positive number, got {self.meter}")
        up = (root.findtext("asset/up_axis") or "Y_UP").strip()
        if up not in TO_Z_UP:
            raise self.error(root.find("asset/up_axis"), f"<up_axis> must be X_UP, Y_UP or Z_UP, got {up!r}")
        self.doc.up_axis = up  # type: ignore[assignment]
        self.root_transform = scale_matrix(self.meter, self.meter, self.meter)
        if apply_up_axis:
            self.root_transform[:3, :3] = TO_Z_UP[up] * self.meter

    def read(self) -> ColladaDocument:
        scene = self._visual_scene()
        if scene is None:
            for geometry in self.root.iterfind("library_geometries/geometry"):
                self._geometry(geometry, self.root_transform, {}, ())
        else:
            for node in scene.findall("node"):
                self._node(node, self.root_transform, set())
        return self.doc

    # --- errors -----------------------------------------------------------------------------

    def where(self, element: ET.Element | None) -> str:
        """``<path/with[ids]> (line L, column C)`` of an element, for messages."""
        if element is None:
            return "<COLLADA>"
        steps = []
        current: ET.Element | None = element
        while current is not None and current is not self.root:
            key = current.get("id") or current.get("sid") or current.get("name")
            steps.append(f"{current.tag}[{key}]" if key else current.tag)
            current = self.parents.get(id(current))
        line, column = self.positions.get(id(element), (0, 0))
        return f"<{'/'.join(reversed(steps)) or 'COLLADA'}> (line {line}, column {column})"

    def error(self, element: ET.Element | None, message: str) -> ColladaError:
        return ColladaError(f"{self.where(element)}: {message}")

    def _number(self, element: ET.Element, text: str) -> float:
        try:
            return float(text)
        except ValueError as exc:
            raise self.error(element, f"expected a number, got {text[:40]!r}") from exc

    def _floats(self, element: ET.Element) -> np.ndarray:
        try:
            return np.array((element.text or "").split(), dtype=np.float64)
        except ValueError as exc:
            bad = next(v for v in (element.text or "").split() if not _is_float(v))
            raise self.error(element, f"expected numbers, found {bad[:40]!r}") from exc

    def _ints(self, element: ET.Element | None) -> np.ndarray:
        text = element.text if element is not None else ""
        try:
            return np.array((text or "").split(), dtype=np.int64)
        except ValueError as exc:
            bad = next(v for v in (text or "").split() if not v.lstrip("-").isdigit())
            raise self.error(element, f"expected integers, found {bad[:40]!r}") from exc

    # --- scene graph ------------------------------------------------------------------------

    def _ref(self, kind: str, url: str | None) -> ET.Element | None:
        if not url or not url.startswith("#"):
            return None
        table = self.nodes if kind == "node" else self.libraries[kind]
        return table.get(url[1:])

    def _visual_scene(self) -> ET.Element | None:
        instance = self.root.find("scene/instance_visual_scene")
        if instance is not None:
            scene = self._ref("visual_scene", instance.get("url"))
            if scene is None:
                raise self.error(
                    instance,
                    f"url={instance.get('url')!r} names no <visual_scene> in <library_visual_scenes>",
                )
            return scene
        return self.root.find("library_visual_scenes/visual_scene")

    def _node(self, node: ET.Element, parent: np.ndarray, visiting: set[int]) -> None:
        T = parent.copy()
        for child in node:
            if child.tag in ("matrix", "translate", "rotate", "scale"):
                T = T @ self._transform(child)
            elif child.tag in ("lookat", "skew"):
                self.doc.skipped.append(f"{self.where(child)} (not supported; the node is placed without it)")
        names = tuple(n for n in (node.get("id"), node.get("name")) if n)
        for child in node:
            if child.tag == "node":
                self._node(child, T, visiting)
            elif child.tag == "instance_node":
                target = self._ref("node", child.get("url"))
                if target is None or id(target) in visiting:
                    self.doc.skipped.append(f"{self.where(child)} (names a missing or circular node)")
                    continue
                self._node(target, T, visiting | {id(target)})
            elif child.tag == "instance_geometry":
                geometry = self._ref("geometry", child.get("url"))
                if geometry is None:
                    self.doc.skipped.append(f"{self.where(child)} (names no <geometry>)")
                    continue
                bindings = {
                    m.get("symbol", ""): m.get("target", "")
                    for m in child.iterfind("bind_material/technique_common/instance_material")
                }
                self._geometry(geometry, T, bindings, names)
            elif child.tag == "instance_controller":
                self.doc.skipped.append(f"{self.where(child)} (skinned meshes are not supported)")

    def _geometry(
        self, geometry: ET.Element, T: np.ndarray, bindings: dict[str, str], names: tuple[str, ...]
    ) -> None:
        mesh = geometry.find("mesh")
        if mesh is None:
            self.doc.skipped.append(f"{self.where(geometry)} (only <mesh> geometry is read)")
            return
        names = names + tuple(n for n in (geometry.get("id"), geometry.get("name")) if n)
        flip = np.linalg.det(T[:3, :3]) < 0
        for primitive in mesh:
            if primitive.tag not in PRIMITIVES:
                continue
            positions, triangles = self._primitive(mesh, primitive)
            if len(triangles) == 0:
                continue
            used, inverse = np.unique(triangles, return_inverse=True)
            vertices = positions[used] @ T[:3, :3].T + T[:3, 3]
            tris = inverse.reshape(-1, 3).astype(np.int64)
            color, texture = self._material(
                bindings.get(primitive.get("material", ""), primitive.get("material"))
            )
            self.doc.pieces.append(
                ColladaPiece(vertices, tris[:, ::-1].copy() if flip else tris, color, texture, names)
            )

    # --- geometry ---------------------------------------------------------------------------

    def _primitive(self, mesh: ET.Element, primitive: ET.Element) -> tuple[np.ndarray, np.ndarray]:
        inputs = primitive.findall("input")
        if not inputs:
            raise self.error(primitive, "has no <input>")
        stride = 1 + max(int(self._number(i, i.get("offset", "0"))) for i in inputs)
        vertex_input = next((i for i in inputs if i.get("semantic") in ("VERTEX", "POSITION")), None)
        if vertex_input is None:
            raise self.error(primitive, "has no VERTEX input")
        positions = self._positions(mesh, vertex_input)
        offset = int(self._number(vertex_input, vertex_input.get("offset", "0")))
        polygons = [self._indices(p, stride, offset) for p in primitive.findall("p")]
        if primitive.find("ph") is not None:
            self.doc.skipped.append(f"{self.where(primitive.find('ph'))} (polygon holes are not read)")
        if primitive.tag == "triangles":
            flat = np.concatenate(polygons) if polygons else np.zeros(0, dtype=np.int64)
            triangles = flat[: len(flat) // 3 * 3].reshape(-1, 3)
        elif primitive.tag == "polylist":
            counts = self._ints(primitive.find("vcount"))
            flat = np.concatenate(polygons) if polygons else np.zeros(0, dtype=np.int64)
            if counts.sum() > len(flat):
                raise self.error(primitive, "has fewer indices than its <vcount> says")
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
            triangles = _fans(flat[s : s + c] for s, c in zip(starts, counts, strict=True))
        elif primitive.tag in ("polygons", "trifans"):
            triangles = _fans(iter(polygons))
        else:
            triangles = _strips(polygons)
        if triangles.size and (triangles.max() >= len(positions) or triangles.min() < 0):
            raise self.error(primitive, f"indexes outside its {len(positions)} positions")
        return positions, triangles

    def _positions(self, mesh: ET.Element, vertex_input: ET.Element) -> np.ndarray:
        url = vertex_input.get("source")
        local = _first_by_id(e for e in mesh if e.tag in ("source", "vertices"))
        source = local.get(url[1:]) if url and url.startswith("#") else None
        if source is not None and source.tag == "vertices":
            position = next((i for i in source.findall("input") if i.get("semantic") == "POSITION"), None)
            ref = position.get("source") if position is not None else None
            source = local.get(ref[1:]) if ref and ref.startswith("#") else None
        if source is None or source.tag != "source":
            raise self.error(vertex_input, f"names a position source {url!r} that this <mesh> lacks")
        array = source.find("float_array")
        if array is None:
            raise self.error(source, "has no <float_array>")
        values = self._floats(array)
        accessor = source.find("technique_common/accessor")
        stride = int(self._number(accessor, accessor.get("stride", "3"))) if accessor is not None else 3
        if stride < 3 or len(values) % stride:
            raise self.error(array, f"holds {len(values)} numbers, not a list of xyz positions")
        positions = values.reshape(-1, stride)[:, :3]
        if not np.isfinite(positions).all():
            raise self.error(array, "has non-finite positions")
        return positions

    def _indices(self, p: ET.Element, stride: int, offset: int) -> np.ndarray:
        flat = self._ints(p)
        if len(flat) % stride:
            raise self.error(p, f"has {len(flat)} indices, not a multiple of {stride}")
        return flat.reshape(-1, stride)[:, offset]

    def _transform(self, element: ET.Element) -> np.ndarray:
        values = self._floats(element)
        wanted = {"matrix": 16, "translate": 3, "rotate": 4, "scale": 3}[element.tag]
        if len(values) != wanted or not np.isfinite(values).all():
            raise self.error(element, f"needs {wanted} finite numbers, got {len(values)}")
        T = np.eye(4)
        if element.tag == "matrix":
            T = values.reshape(4, 4)
        elif element.tag == "translate":
            T[:3, 3] = values
        elif element.tag == "scale":
            T = scale_matrix(*values)
        else:
            axis = values[:3]
            norm = np.linalg.norm(axis)
            if norm < 1e-12:
                raise self.error(element, "needs a non-zero axis")
            x, y, z = axis / norm
            angle = math.radians(values[3])
            c, s, C = math.cos(angle), math.sin(angle), 1.0 - math.cos(angle)
            T[:3, :3] = [
                [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
                [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
                [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
            ]
        return T

    # --- materials --------------------------------------------------------------------------

    def _material(self, target: str | None) -> tuple[Rgb | None, str | None]:
        material = self.libraries["material"].get(target.lstrip("#")) if target else None
        if material is None:
            return None, None
        effect = self._ref("effect", _attr(material, "instance_effect", "url"))
        if effect is None:
            return None, None
        for profile in effect.iterfind("profile_COMMON"):
            for technique in profile.iterfind("technique"):
                for shader in technique:
                    if shader.tag not in SHADERS:
                        continue
                    slot = shader.find("diffuse")
                    if slot is None:
                        slot = shader.find("emission")
                    if slot is None:
                        continue
                    texture = slot.find("texture")
                    if texture is not None:
                        return None, self._image_file(profile, texture.get("texture", ""))
                    return parse_color(slot.findtext("color")), None
        return None, None

    def _image_file(self, profile: ET.Element, sampler_sid: str) -> str | None:
        params = {p.get("sid"): p for p in profile.iter("newparam")}
        image_id = sampler_sid
        sampler = params.get(sampler_sid)
        if sampler is not None:
            surface_sid = sampler.findtext("sampler2D/source")
            surface = params.get(surface_sid) if surface_sid else None
            image_id = (surface.findtext("surface/init_from") if surface is not None else None) or ""
            if not image_id:
                image_id = _attr(sampler, "sampler2D/instance_image", "url").lstrip("#")
        image = self.libraries["image"].get(image_id.strip())
        if image is None:
            return None
        path = image.findtext("init_from/ref") or image.findtext("init_from")
        if not path:
            return None
        path = urllib.parse.unquote(path.strip())
        return path[len("file://") :] if path.startswith("file://") else path


def _first_by_id(elements: Iterator[ET.Element]) -> dict[str, ET.Element]:
    """Elements by id, the first of each id winning (a valid document has each id once)."""
    table: dict[str, ET.Element] = {}
    for element in elements:
        key = element.get("id")
        if key and key not in table:
            table[key] = element
    return table


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _attr(element: ET.Element, path: str, name: str) -> str:
    child = element.find(path)
    return child.get(name, "") if child is not None else ""


def _fans(polygons: Iterator[np.ndarray]) -> np.ndarray:
    """Triangles of convex polygons by fanning from their first vertex."""
    triangles = [
        np.column_stack([np.full(len(p) - 2, p[0]), p[1:-1], p[2:]]) for p in polygons if len(p) >= 3
    ]
    return np.concatenate(triangles).astype(np.int64) if triangles else np.zeros((0, 3), dtype=np.int64)


def _strips(strips: list[np.ndarray]) -> np.ndarray:
    """Triangles of triangle strips, every second one turned round to keep the winding."""
    triangles = []
    for strip in strips:
        for k in range(len(strip) - 2):
            a, b, c = strip[k], strip[k + 1], strip[k + 2]
            triangles.append((a, b, c) if k % 2 == 0 else (b, a, c))
    return np.asarray(triangles, dtype=np.int64).reshape(-1, 3)

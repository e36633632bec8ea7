"""A minimal Collada (.dae) reader: triangles, node transforms, units and diffuse colours.

Open3D 0.20 (the CPU wheel) reads no Collada at all, and Gazebo worlds are full of it, so this reads
the part of Collada 1.4/1.5 that static scenery uses:

* ``<library_geometries>``: ``<mesh>`` with ``<triangles>``, ``<polylist>``, ``<polygons>``,
  ``<trifans>`` and ``<tristrips>`` (polygons fan-triangulated); ``<lines>`` have no surface and
  are left out;
* ``<library_visual_scenes>``: the scene's node tree with ``<matrix>``, ``<translate>``,
  ``<rotate>`` and ``<scale>`` composed in document order, ``<instance_node>`` and
  ``<instance_geometry>`` with its material bindings;
* ``<asset><unit meter>``: everything is scaled to metres. ``<up_axis>`` is ignored, as Gazebo
  ignores it (a Y-up mesh needs a rotation in the SDF there too);
* materials: the effect's diffuse ``<color>``, or its ``<texture>`` traced through the sampler and
  surface parameters to an image file.

Skinned controllers, ``<lookat>`` and ``<skew>`` are not read; they are listed in
:attr:`ColladaDocument.skipped` so the importer can say so.
"""

from __future__ import annotations

import math
import urllib.parse
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from sage.scenes.importers.materials import parse_color
from sage.scenes.importers.surfaces import Rgb
from sage.scenes.importers.transforms import scale_matrix

PRIMITIVES = ("triangles", "polylist", "polygons", "trifans", "tristrips")
SHADERS = ("phong", "lambert", "blinn", "constant")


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


def parse_collada(text: str | bytes) -> ColladaDocument:
    """Read a Collada document's visible triangles (see the module docstring for what is read)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ColladaError(f"not well-formed XML: {exc}") from exc
    for element in root.iter():
        if isinstance(element.tag, str):
            element.tag = element.tag.rsplit("}", 1)[-1]
    if root.tag != "COLLADA":
        raise ColladaError(f"the root element is <{root.tag}>, not <COLLADA>")
    return _Reader(root).read()


class _Reader:
    def __init__(self, root: ET.Element) -> None:
        self.root = root
        self.by_id = {e.get("id"): e for e in root.iter() if e.get("id")}
        unit = root.find("asset/unit")
        self.meter = float(unit.get("meter", "1")) if unit is not None else 1.0
        if not math.isfinite(self.meter) or self.meter <= 0:
            raise ColladaError(f"<unit meter> must be a positive number, got {self.meter}")
        self.doc = ColladaDocument()

    def read(self) -> ColladaDocument:
        scene = self._visual_scene()
        unit = scale_matrix(self.meter, self.meter, self.meter)
        if scene is None:
            for geometry in self.root.iterfind("library_geometries/geometry"):
                self._geometry(geometry, unit, {}, ())
        else:
            for node in scene.findall("node"):
                self._node(node, unit, set())
        return self.doc

    def _ref(self, url: str | None) -> ET.Element | None:
        return self.by_id.get(url[1:]) if url and url.startswith("#") else None

    def _visual_scene(self) -> ET.Element | None:
        instance = self.root.find("scene/instance_visual_scene")
        if instance is not None:
            scene = self._ref(instance.get("url"))
            if scene is None:
                raise ColladaError(
                    f"<instance_visual_scene url={instance.get('url')!r}> names no visual scene"
                )
            return scene
        return self.root.find("library_visual_scenes/visual_scene")

    def _node(self, node: ET.Element, parent: np.ndarray, visiting: set[int]) -> None:
        T = parent.copy()
        label = node.get("name") or node.get("id") or "(unnamed)"
        for child in node:
            if child.tag in ("matrix", "translate", "rotate", "scale"):
                T = T @ _transform(child)
            elif child.tag in ("lookat", "skew"):
                self.doc.skipped.append(
                    f"<node {label!r}>/<{child.tag}> (not supported; the node is placed without it)"
                )
        names = tuple(n for n in (node.get("id"), node.get("name")) if n)
        for child in node:
            if child.tag == "node":
                self._node(child, T, visiting)
            elif child.tag == "instance_node":
                target = self._ref(child.get("url"))
                if target is None or id(target) in visiting:
                    self.doc.skipped.append(
                        f"<node {label!r}>/<instance_node url={child.get('url')!r}> (missing or circular)"
                    )
                    continue
                self._node(target, T, visiting | {id(target)})
            elif child.tag == "instance_geometry":
                geometry = self._ref(child.get("url"))
                if geometry is None:
                    self.doc.skipped.append(
                        f"<node {label!r}>/<instance_geometry url={child.get('url')!r}> (no such geometry)"
                    )
                    continue
                bindings = {
                    m.get("symbol", ""): m.get("target", "")
                    for m in child.iterfind("bind_material/technique_common/instance_material")
                }
                self._geometry(geometry, T, bindings, names)
            elif child.tag == "instance_controller":
                self.doc.skipped.append(
                    f"<node {label!r}>/<instance_controller> (skinned meshes are not supported)"
                )

    def _geometry(
        self, geometry: ET.Element, T: np.ndarray, bindings: dict[str, str], names: tuple[str, ...]
    ) -> None:
        mesh = geometry.find("mesh")
        label = geometry.get("name") or geometry.get("id") or "(unnamed)"
        if mesh is None:
            self.doc.skipped.append(f"<geometry {label!r}> (only <mesh> geometry is read)")
            return
        names = names + tuple(n for n in (geometry.get("id"), geometry.get("name")) if n)
        flip = np.linalg.det(T[:3, :3]) < 0
        for primitive in mesh:
            if primitive.tag not in PRIMITIVES:
                continue
            positions, triangles = self._primitive(mesh, primitive, label)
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

    def _primitive(
        self, mesh: ET.Element, primitive: ET.Element, label: str
    ) -> tuple[np.ndarray, np.ndarray]:
        inputs = primitive.findall("input")
        if not inputs:
            raise ColladaError(f"<geometry {label!r}>/<{primitive.tag}> has no <input>")
        stride = 1 + max(int(i.get("offset", "0")) for i in inputs)
        vertex_input = next((i for i in inputs if i.get("semantic") in ("VERTEX", "POSITION")), None)
        if vertex_input is None:
            raise ColladaError(f"<geometry {label!r}>/<{primitive.tag}> has no VERTEX input")
        positions = self._positions(mesh, vertex_input.get("source"), label)
        offset = int(vertex_input.get("offset", "0"))
        polygons = [self._indices(p, stride, offset, label) for p in primitive.findall("p")]
        if primitive.tag == "triangles":
            flat = np.concatenate(polygons) if polygons else np.zeros(0, dtype=np.int64)
            triangles = flat[: len(flat) // 3 * 3].reshape(-1, 3)
        elif primitive.tag == "polylist":
            counts = _ints(primitive.findtext("vcount", ""))
            flat = np.concatenate(polygons) if polygons else np.zeros(0, dtype=np.int64)
            if counts.sum() > len(flat):
                raise ColladaError(
                    f"<geometry {label!r}>/<polylist> has fewer indices than its <vcount> says"
                )
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
            triangles = _fans(flat[s : s + c] for s, c in zip(starts, counts, strict=True))
        elif primitive.tag in ("polygons", "trifans"):
            triangles = _fans(iter(polygons))
        else:
            triangles = _strips(polygons)
        if triangles.size and triangles.max() >= len(positions):
            raise ColladaError(
                f"<geometry {label!r}>/<{primitive.tag}> indexes past its {len(positions)} positions"
            )
        return positions, triangles

    def _positions(self, mesh: ET.Element, url: str | None, label: str) -> np.ndarray:
        source = self._ref(url)
        if source is not None and source.tag == "vertices":
            position = next((i for i in source.findall("input") if i.get("semantic") == "POSITION"), None)
            source = self._ref(position.get("source")) if position is not None else None
        if source is None or source.tag != "source":
            raise ColladaError(f"<geometry {label!r}> names a position source {url!r} that does not exist")
        array = source.find("float_array")
        if array is None:
            raise ColladaError(f"<geometry {label!r}>/<source {source.get('id')!r}> has no <float_array>")
        values = np.array(array.text.split() if array.text else [], dtype=np.float64)
        accessor = source.find("technique_common/accessor")
        stride = int(accessor.get("stride", "3")) if accessor is not None else 3
        if stride < 3 or len(values) % stride:
            raise ColladaError(
                f"<geometry {label!r}>/<source {source.get('id')!r}> is not a list of xyz positions"
            )
        positions = values.reshape(-1, stride)[:, :3]
        if not np.isfinite(positions).all():
            raise ColladaError(f"<geometry {label!r}>/<source {source.get('id')!r}> has non-finite positions")
        return positions

    @staticmethod
    def _indices(p: ET.Element, stride: int, offset: int, label: str) -> np.ndarray:
        flat = _ints(p.text or "")
        if len(flat) % stride:
            raise ColladaError(
                f"<geometry {label!r}>: a <p> has {len(flat)} indices, not a multiple of {stride}"
            )
        return flat.reshape(-1, stride)[:, offset]

    def _material(self, target: str | None) -> tuple[Rgb | None, str | None]:
        material = self.by_id.get(target.lstrip("#")) if target else None
        if material is None:
            return None, None
        effect = self._ref(_attr(material, "instance_effect", "url"))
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
        image = self.by_id.get(image_id)
        if image is None:
            return None
        path = image.findtext("init_from/ref") or image.findtext("init_from")
        if not path:
            return None
        path = urllib.parse.unquote(path.strip())
        return path[len("file://") :] if path.startswith("file://") else path


def _attr(element: ET.Element, path: str, name: str) -> str:
    child = element.find(path)
    return child.get(name, "") if child is not None else ""


def _ints(text: str) -> np.ndarray:
    try:
        return np.array(text.split(), dtype=np.int64)
    except ValueError as exc:
        raise ColladaError(f"expected a list of integers, got {text[:40]!r}") from exc


def _transform(element: ET.Element) -> np.ndarray:
    try:
        values = [float(v) for v in (element.text or "").split()]
    except ValueError as exc:
        raise ColladaError(f"<{element.tag}> holds something other than numbers") from exc
    wanted = {"matrix": 16, "translate": 3, "rotate": 4, "scale": 3}[element.tag]
    if len(values) != wanted or not all(math.isfinite(v) for v in values):
        raise ColladaError(f"<{element.tag}> needs {wanted} finite numbers, got {len(values)}")
    T = np.eye(4)
    if element.tag == "matrix":
        T = np.array(values).reshape(4, 4)
    elif element.tag == "translate":
        T[:3, 3] = values
    elif element.tag == "scale":
        T = scale_matrix(*values)
    else:
        axis = np.array(values[:3])
        norm = np.linalg.norm(axis)
        if norm < 1e-12:
            raise ColladaError("<rotate> needs a non-zero axis")
        x, y, z = axis / norm
        angle = math.radians(values[3])
        c, s, C = math.cos(angle), math.sin(angle), 1.0 - math.cos(angle)
        T[:3, :3] = [
            [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
            [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
            [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
        ]
    return T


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

"""Gazebo SDF worlds (versions 1.4 to 1.7) read into a tree of models, links and visual surfaces.

What is read:

* ``<world>`` with inline ``<model>``s and ``<include>``s; a file holding only ``<model>``s (a
  model's own ``model.sdf``) reads as a world of those models.
* ``<include><uri>model://NAME</uri>``: NAME is looked up on the model search path in order (the
  ``--models`` folders, then ``GAZEBO_MODEL_PATH``), as Gazebo does; a model folder's
  ``model.config`` names its SDF file (the highest version up to 1.7 is taken), or ``model.sdf``
  is used. The include's ``<name>`` renames the model and its ``<pose>`` replaces the model's own.
  ``<include>`` inside a ``<model>`` nests the included model.
* Poses: ``<pose>x y z roll pitch yaw</pose>`` on models, nested models, links, visuals and frames,
  each relative to its parent (world <- model <- nested model <- link <- visual), or, in SDF 1.7,
  to the frame named by ``relative_to`` (a link, nested model or ``<frame>`` of the same scope,
  ``__model__``, or ``world``).
* Visual geometry: ``<box>``, ``<cylinder>``, ``<sphere>``, ``<plane>`` and ``<mesh>`` (with
  ``<scale>``, ``<submesh>``) through :mod:`.meshes`. Collisions are not read: the simulator's
  renderer, lidar and ground truth all work on the visible geometry.
* Colours: ``<material><diffuse>``, then a PBR ``<albedo_map>``'s mean colour, then a
  ``<script>`` material (Gazebo's stock names or the model's OGRE scripts), then the mesh's own
  materials, then Gazebo's default grey.

Elements without geometry (physics, lights, plugins, joints, sensors, collisions, ...) are passed
over. Geometry that cannot be read (a missing mesh, ``<heightmap>``, ``<actor>``, an element this
reader does not know) is an error naming the file and the element; with ``keep_going`` it is
skipped and the rest is read.
"""

from __future__ import annotations

import math
import urllib.parse
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from sage.scenes.importers.materials import (
    DEFAULT_COLOR_RGB,
    GAZEBO_MATERIALS,
    find_script_material,
    parse_color,
    read_texture_color,
)
from sage.scenes.importers.meshes import MeshLoader, MeshReadError
from sage.scenes.importers.problems import ProblemLog
from sage.scenes.importers.surfaces import (
    Rgb,
    Surface,
    box_surface,
    cylinder_surface,
    plane_surface,
    sphere_surface,
)
from sage.scenes.importers.transforms import parse_pose, scale_matrix

SUPPORTED_VERSIONS = ((1, 4), (1, 5), (1, 6), (1, 7))

PrimitiveKind = Literal["box", "cylinder", "sphere", "plane", "mesh"]

_WORLD_SKIPPED = {
    "physics", "scene", "gui", "light", "plugin", "gravity", "magnetic_field", "atmosphere",
    "spherical_coordinates", "wind", "audio", "state", "joint",
}  # fmt: skip
_MODEL_HANDLED = {
    "pose", "link", "static", "self_collide", "allow_auto_disable", "enable_wind", "joint", "plugin", "gripper",
}  # fmt: skip
_INCLUDE_SKIPPED = {"static", "plugin"}
_LINK_SKIPPED = {
    "inertial", "collision", "sensor", "projector", "audio_sink", "audio_source", "battery", "light",
    "particle_emitter", "gravity", "enable_wind", "self_collide", "kinematic", "must_be_base_link",
    "velocity_decay", "enable_gravity",
}  # fmt: skip
_VISUAL_SKIPPED = {"cast_shadows", "laser_retro", "transparency", "meta", "plugin", "visibility_flags"}
_MATERIAL_KNOWN = {
    "ambient", "diffuse", "specular", "emissive", "script", "shader", "lighting", "double_sided", "pbr",
    "render_order",
}  # fmt: skip
_UNSUPPORTED_GEOMETRY = {"heightmap", "image", "polyline", "capsule", "ellipsoid"}


@dataclass(frozen=True)
class ImportedVisual:
    """One visual: its surfaces in its geometry frame and where that frame is in the world.

    ``primitive`` and ``dims_m`` keep what the geometry was (box size; cylinder radius and length;
    sphere radius; plane size; a mesh's scale) so that upright boxes and cylinders can stay exact
    primitives in the scene.
    """

    element: str
    T_world: np.ndarray
    primitive: PrimitiveKind
    dims_m: tuple[float, ...]
    surfaces: tuple[Surface, ...]


@dataclass(frozen=True)
class ImportedLink:
    name: str
    visuals: tuple[ImportedVisual, ...]


@dataclass(frozen=True)
class ImportedModel:
    """A model instance with its links and nested models; ``uri_name`` is NAME of ``model://NAME``."""

    name: str
    uri_name: str | None
    file: str
    element: str
    T_world: np.ndarray
    links: tuple[ImportedLink, ...]
    models: tuple[ImportedModel, ...]

    def names(self) -> list[str]:
        """Names to label the model by, most specific first."""
        return [n for n in (self.name, self.uri_name) if n]


@dataclass(frozen=True)
class ImportedWorld:
    name: str
    file: str
    models: tuple[ImportedModel, ...]


def read_world(path: Path, model_paths: Sequence[Path], problems: ProblemLog) -> ImportedWorld:
    """Read an SDF world (or model) file; ``model_paths`` is the search path for ``model://`` URIs."""
    return _SdfReader(list(model_paths), problems).world(path)


def _parse_file(path: Path) -> ET.Element:
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ValueError(f"cannot read SDF file {path}: {exc}") from exc
    if root.tag != "sdf":
        raise ValueError(f"{path} is not an SDF file: its root element is <{root.tag}>, not <sdf>")
    return root


def _version(text: str | None) -> tuple[int, int] | None:
    try:
        major, minor = (text or "").strip().split(".")[:2]
        return int(major), int(minor)
    except ValueError:
        return None


@dataclass(frozen=True)
class _Placement:
    """A model to place: its element and file, its element path, name, URI NAME and pose element."""

    model: ET.Element
    file: Path
    element: str
    name: str
    uri_name: str | None
    pose: ET.Element | None


@dataclass
class _Frame:
    """A named frame of a scope: its pose element and the frame it is relative to by default."""

    pose: ET.Element | None
    default_parent: str | None
    element: str


@dataclass
class _Scope:
    """The frames of a world or model that ``relative_to`` may name, resolved to world transforms."""

    T_world: np.ndarray
    file: str
    element: str
    world_level: bool
    frames: dict[str, _Frame] = field(default_factory=dict)
    _resolved: dict[str, np.ndarray] = field(default_factory=dict)
    _resolving: set[str] = field(default_factory=set)

    def frame(self, name: str | None) -> np.ndarray:
        """World transform of a frame of this scope (None, ``__model__`` or ``world``: the scope's own)."""
        if name is None or name in ("", "__model__") or (self.world_level and name == "world"):
            return self.T_world
        if name == "world":
            return np.eye(4)
        if name in self._resolved:
            return self._resolved[name]
        if name not in self.frames:
            raise ValueError(f"relative_to={name!r} names no frame, link or model of {self.element}")
        if name in self._resolving:
            raise ValueError(f"the poses of {self.element} refer to each other in a cycle through {name!r}")
        self._resolving.add(name)
        entry = self.frames[name]
        T = self.pose(entry.pose, entry.default_parent)
        self._resolving.discard(name)
        self._resolved[name] = T
        return T

    def pose(self, pose: ET.Element | None, default_parent: str | None) -> np.ndarray:
        """World transform of a ``<pose>`` element of this scope (missing: the parent frame itself)."""
        if pose is None:
            return self.frame(default_parent)
        if pose.get("frame"):
            raise ValueError(f"<pose frame={pose.get('frame')!r}> (SDF 1.5/1.6 frames) is not supported")
        if pose.get("rotation_format", "euler_rpy") != "euler_rpy" or pose.get("degrees", "false") != "false":
            raise ValueError("only <pose> as 'x y z roll pitch yaw' in radians is supported (SDF 1.4 to 1.7)")
        parent = pose.get("relative_to") or default_parent
        return self.frame(parent) @ parse_pose(pose.text)


class _SdfReader:
    def __init__(self, model_paths: list[Path], problems: ProblemLog) -> None:
        self.model_paths = model_paths
        self.problems = problems
        self.meshes = MeshLoader(problems)
        self._model_files: dict[Path, ET.Element] = {}

    # -- files and URIs -------------------------------------------------------------------------

    def world(self, path: Path) -> ImportedWorld:
        root = _parse_file(path)
        self._check_version(root, path)
        file = str(path)
        world = root.find("world")
        if world is None:
            if root.find("model") is None:
                raise ValueError(f"{path} holds neither a <world> nor a <model>")
            world, name, element = root, path.stem, "sdf"
        else:
            name = world.get("name", path.stem)
            element = f"world[{name}]"
        scope = _Scope(np.eye(4), file, element, world_level=True)
        placements = self._placements(world, scope, path, element, _WORLD_SKIPPED)
        models = [m for p in placements for m in [self._place(p, scope)] if m is not None]
        return ImportedWorld(name=name, file=file, models=tuple(models))

    def _check_version(self, root: ET.Element, path: Path) -> None:
        version = _version(root.get("version"))
        if version not in SUPPORTED_VERSIONS:
            self.problems.warning(
                str(path), "sdf", f"version {root.get('version')!r} is outside 1.4 to 1.7; reading it as 1.7"
            )

    def resolve_uri(self, uri: str, file: Path) -> Path | None:
        """A ``model://``, ``package://``, ``file://`` or relative URI as a path (None if not found)."""
        uri = urllib.parse.unquote(uri.strip())
        for scheme in ("model://", "package://"):
            if uri.startswith(scheme):
                name, _, rest = uri[len(scheme) :].partition("/")
                for directory in self.model_paths:
                    if (directory / name).is_dir():
                        return directory / name / rest if rest else directory / name
                return None
        if "://" in uri and not uri.startswith("file://"):
            return None
        path = Path(uri[len("file://") :] if uri.startswith("file://") else uri)
        return path if path.is_absolute() else file.parent / path

    def _model_file(self, directory: Path) -> Path:
        """The SDF file of a model folder: from ``model.config`` (highest version up to 1.7) or ``model.sdf``."""
        config = directory / "model.config"
        if config.is_file():
            try:
                entries = ET.parse(config).getroot().findall("sdf")
            except ET.ParseError as exc:
                raise ValueError(f"{config} is not valid XML: {exc}") from exc
            ranked = []
            for entry in entries:
                version = _version(entry.get("version")) or (0, 0)
                ranked.append((version <= SUPPORTED_VERSIONS[-1], version, (entry.text or "").strip()))
            ranked = [r for r in ranked if r[2]]
            if ranked:
                return directory / max(ranked)[2]
        if (directory / "model.sdf").is_file():
            return directory / "model.sdf"
        raise ValueError(
            f"model folder {directory} has neither a model.config naming an SDF file nor a model.sdf"
        )

    def _include_root(
        self, include: ET.Element, file: Path, element: str
    ) -> tuple[ET.Element, Path, str] | None:
        """The ``<model>`` element an include names, its file and NAME; None (with an error) if missing."""
        uri = (include.findtext("uri") or "").strip()
        if not uri:
            self.problems.error(str(file), element, "<include> has no <uri>")
            return None
        target = self.resolve_uri(uri, file)
        if target is None or not target.exists():
            where = ", ".join(str(p) for p in self.model_paths) or "(empty)"
            self.problems.error(
                str(file), element, f"model {uri!r} not found on the model search path: {where}"
            )
            return None
        try:
            sdf_file = self._model_file(target) if target.is_dir() else target
            if sdf_file not in self._model_files:
                root = _parse_file(sdf_file)
                self._check_version(root, sdf_file)
                self._model_files[sdf_file] = root
        except ValueError as exc:
            self.problems.error(str(file), element, f"model {uri!r}: {exc}")
            return None
        model = self._model_files[sdf_file].find("model")
        if model is None:
            self.problems.error(str(sdf_file), "sdf", f"included as {uri!r} but holds no <model>")
            return None
        uri_name = target.name if target.is_dir() else target.stem
        return model, sdf_file, uri_name

    # -- scopes and placements ------------------------------------------------------------------

    def _placements(
        self, parent: ET.Element, scope: _Scope, file: Path, element: str, handled: set[str]
    ) -> list[_Placement]:
        """The models and includes of a world or model; ``<frame>``s are registered in ``scope``.

        ``handled`` names the other children the caller reads or passes over on purpose.
        """
        placements = []
        for child in parent:
            tag = child.tag
            if tag == "model":
                name = child.get("name", "")
                placement = _Placement(
                    child, file, f"{element}/model[{name}]", name, None, child.find("pose")
                )
            elif tag == "include":
                found = self._include(child, file, element)
                if found is None:
                    continue
                placement = found
            elif tag == "frame":
                name = child.get("name", "")
                scope.frames[name] = _Frame(
                    child.find("pose"), child.get("attached_to") or None, f"{element}/frame[{name}]"
                )
                continue
            else:
                if tag not in handled:
                    self._unknown(file, f"{element}/{tag}", tag)
                continue
            scope.frames.setdefault(placement.name, _Frame(placement.pose, None, placement.element))
            placements.append(placement)
        return placements

    def _include(self, include: ET.Element, file: Path, parent_element: str) -> _Placement | None:
        """An ``<include>`` as a placement, its element path named by its name (or URI until known)."""
        given = (include.findtext("name") or "").strip()
        element = f"{parent_element}/include[{given or (include.findtext('uri') or '').strip()}]"
        found = self._include_root(include, file, element)
        if found is None:
            return None
        model, model_file, uri_name = found
        for sub in include:
            if sub.tag not in {"uri", "name", "pose", *_INCLUDE_SKIPPED}:
                self.problems.error(
                    str(file), f"{element}/{sub.tag}", f"<{sub.tag}> in an <include> is not supported"
                )
        name = given or model.get("name", uri_name)
        pose = include.find("pose")
        return _Placement(
            model,
            model_file,
            f"{parent_element}/include[{name}]",
            name,
            uri_name,
            pose if pose is not None else model.find("pose"),
        )

    def _unknown(self, file: Path, element: str, tag: str) -> None:
        if tag in ("actor", "road", "population", *_UNSUPPORTED_GEOMETRY):
            self.problems.error(str(file), element, f"<{tag}> is not supported; its geometry is left out")
        else:
            self.problems.error(str(file), element, f"unknown element <{tag}>")

    def _place(self, placement: _Placement, scope: _Scope) -> ImportedModel | None:
        try:
            T_world = scope.pose(placement.pose, None)
        except ValueError as exc:
            self.problems.error(str(placement.file), f"{placement.element}/pose", str(exc))
            return None
        return self._model(placement, T_world)

    def _model(self, placement: _Placement, T_world: np.ndarray) -> ImportedModel:
        model, file, element = placement.model, placement.file, placement.element
        scope = _Scope(T_world, str(file), element, world_level=False)
        for link in model.findall("link"):
            link_name = link.get("name", "")
            scope.frames[link_name] = _Frame(link.find("pose"), None, f"{element}/link[{link_name}]")
        placements = self._placements(model, scope, file, element, _MODEL_HANDLED)
        links = []
        for link in model.findall("link"):
            link_name = link.get("name", "")
            link_element = f"{element}/link[{link_name}]"
            try:
                T_link = scope.frame(link_name)
            except ValueError as exc:
                self.problems.error(str(file), f"{link_element}/pose", str(exc))
                continue
            links.append(
                ImportedLink(link_name, tuple(self._visuals(link, scope, T_link, file, link_element)))
            )
        nested = tuple(m for p in placements for m in [self._place(p, scope)] if m is not None)
        return ImportedModel(
            placement.name, placement.uri_name, str(file), element, T_world, tuple(links), nested
        )

    # -- links and visuals ----------------------------------------------------------------------

    def _visuals(
        self, link: ET.Element, scope: _Scope, T_link: np.ndarray, file: Path, element: str
    ) -> list[ImportedVisual]:
        visuals = []
        for child in link:
            if child.tag in _LINK_SKIPPED or child.tag == "pose":
                continue
            if child.tag != "visual":
                self._unknown(file, f"{element}/{child.tag}", child.tag)
                continue
            path = f"{element}/visual[{child.get('name', '')}]"
            for sub in child:
                if sub.tag not in {"pose", "geometry", "material", *_VISUAL_SKIPPED}:
                    self._unknown(file, f"{path}/{sub.tag}", sub.tag)
            try:
                T_visual = self._visual_pose(child, scope, T_link)
            except ValueError as exc:
                self.problems.error(str(file), f"{path}/pose", str(exc))
                continue
            visual = self._geometry(child, T_visual, file, path)
            if visual is not None:
                visuals.append(visual)
        return visuals

    @staticmethod
    def _visual_pose(visual: ET.Element, scope: _Scope, T_link: np.ndarray) -> np.ndarray:
        pose = visual.find("pose")
        if pose is not None and pose.get("relative_to"):
            return scope.pose(pose, None)
        if pose is not None and pose.get("frame"):
            raise ValueError(f"<pose frame={pose.get('frame')!r}> (SDF 1.5/1.6 frames) is not supported")
        return T_link @ parse_pose(pose.text if pose is not None else None)

    def _geometry(
        self, visual: ET.Element, T_visual: np.ndarray, file: Path, element: str
    ) -> ImportedVisual | None:
        geometry = visual.find("geometry")
        if geometry is None or len(geometry) == 0:
            self.problems.error(str(file), element, "a <visual> needs a <geometry>")
            return None
        shape = geometry[0]
        path = f"{element}/geometry/{shape.tag}"
        color = self._material_color(visual.find("material"), file, f"{element}/material")
        try:
            if shape.tag == "empty":
                return None
            if shape.tag == "box":
                size = _numbers(shape.findtext("size"), 3, "box <size>", positive=True)
                surface = box_surface((size[0], size[1], size[2]), color or DEFAULT_COLOR_RGB)
                return ImportedVisual(path, T_visual, "box", size, (surface,))
            if shape.tag == "cylinder":
                radius = _numbers(shape.findtext("radius"), 1, "cylinder <radius>", positive=True)[0]
                length = _numbers(shape.findtext("length"), 1, "cylinder <length>", positive=True)[0]
                surface = cylinder_surface(radius, length, color or DEFAULT_COLOR_RGB)
                return ImportedVisual(path, T_visual, "cylinder", (radius, length), (surface,))
            if shape.tag == "sphere":
                radius = _numbers(shape.findtext("radius"), 1, "sphere <radius>", positive=True)[0]
                surface = sphere_surface(radius, color or DEFAULT_COLOR_RGB)
                return ImportedVisual(path, T_visual, "sphere", (radius,), (surface,))
            if shape.tag == "plane":
                size = _numbers(shape.findtext("size") or "1 1", 2, "plane <size>", positive=True)
                normal = _numbers(shape.findtext("normal") or "0 0 1", 3, "plane <normal>")
                surface = plane_surface(
                    (size[0], size[1]), (normal[0], normal[1], normal[2]), color or DEFAULT_COLOR_RGB
                )
                return ImportedVisual(path, T_visual, "plane", size, (surface,))
            if shape.tag == "mesh":
                return self._mesh(shape, T_visual, color, file, path)
        except (ValueError, MeshReadError) as exc:
            self.problems.error(str(file), path, str(exc))
            return None
        self._unknown(file, path, shape.tag)
        return None

    def _mesh(
        self, mesh: ET.Element, T_visual: np.ndarray, color: Rgb | None, file: Path, element: str
    ) -> ImportedVisual:
        uri = (mesh.findtext("uri") or "").strip()
        if not uri:
            raise ValueError("a <mesh> needs a <uri>")
        target = self.resolve_uri(uri, file)
        if target is None:
            raise MeshReadError(
                f"mesh {uri!r} cannot be found (model search path: {', '.join(map(str, self.model_paths)) or '(empty)'})"
            )
        scale = _numbers(mesh.findtext("scale") or "1 1 1", 3, "mesh <scale>")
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

    def _material_color(self, material: ET.Element | None, file: Path, element: str) -> Rgb | None:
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
            for p in [self.resolve_uri(u.text or "", file)]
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
        candidate = self.resolve_uri(texture, file) if "://" in texture else None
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


def _numbers(text: str | None, count: int, what: str, positive: bool = False) -> tuple[float, ...]:
    fields = (text or "").split()
    try:
        values = tuple(float(f) for f in fields)
    except ValueError as exc:
        raise ValueError(f"{what} must be {count} numbers, got {text!r}") from exc
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what} must be {count} finite numbers, got {text!r}")
    if positive and not all(v > 0.0 for v in values):
        raise ValueError(f"{what} must be positive, got {text!r}")
    return values

"""The scene model and its file format (``scene.json`` in a scene directory).

A scene is rooms (polygons with a room type), walls (straight boxes with gaps where doors are), doors
(for pictures and for the generator's keep-clear zones) and object instances. An object is a set of
parts in its own frame: boxes, vertical cylinders, or triangle meshes from files next to
``scene.json``; each part is given by the box it fills, so a mesh is scaled into its box. Every object
carries a category, a colour with a name (so "a red chair" can be judged) and a pose on the floor.

Object frame: origin at the centre of the footprint on the floor, +x to the object's right, +y to its
front, z up; ``yaw_rad`` turns it counter-clockwise about z. A part's ``offset_m`` is the bottom
centre of its box in that frame.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import pydantic
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

SCENE_FORMAT_VERSION = 1
SCENE_FILE = "scene.json"

RoomType = Literal[
    "bedroom", "bathroom", "kitchen", "living room", "dining room", "office", "hallway", "unknown"
]
"""``unknown`` is for imported floor plans without room labels; the generator never makes it."""
ROOM_TYPES: tuple[RoomType, ...] = (
    "bedroom",
    "bathroom",
    "kitchen",
    "living room",
    "dining room",
    "office",
    "hallway",
)

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


class SceneFormatError(ValueError):
    """A scene file that cannot be read: the message names the file and what is wrong in it."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


def _unit_color(rgb: Vec3) -> Vec3:
    if not all(0.0 <= c <= 1.0 for c in rgb):
        raise ValueError(f"colours are RGB in [0, 1], got {rgb}")
    return rgb


class Part(_Model):
    """One primitive (or mesh) of an object, filling the box ``size_m`` whose bottom centre is ``offset_m``."""

    shape: Literal["box", "cylinder", "mesh"]
    size_m: Vec3
    offset_m: Vec3 = (0.0, 0.0, 0.0)
    color_rgb: Vec3 | None = Field(default=None, description="None: the object's colour")
    mesh_file: str | None = Field(
        default=None, description="mesh parts: path relative to the scene directory"
    )

    @field_validator("size_m")
    @classmethod
    def _positive(cls, size: Vec3) -> Vec3:
        if not all(s > 0.0 for s in size):
            raise ValueError(f"part sizes must be positive, got {size}")
        return size

    @field_validator("color_rgb")
    @classmethod
    def _color(cls, rgb: Vec3 | None) -> Vec3 | None:
        return None if rgb is None else _unit_color(rgb)

    @model_validator(mode="after")
    def _shape_fields(self) -> Part:
        if self.shape == "cylinder" and not math.isclose(self.size_m[0], self.size_m[1], rel_tol=1e-6):
            raise ValueError(f"a cylinder's size_m must have equal x and y (its diameter), got {self.size_m}")
        if (self.shape == "mesh") != (self.mesh_file is not None):
            raise ValueError("mesh_file must be given for mesh parts and only for them")
        return self


class ObjectPose(_Model):
    """Where an object stands: its frame origin (footprint centre, at height ``z_m``) and heading."""

    x_m: float
    y_m: float
    z_m: float = 0.0
    yaw_rad: float = 0.0


class SceneObject(_Model):
    """An object instance: the unit the renderer's instance ids and the ground truth refer to."""

    id: int = Field(ge=1, le=2**31 - 1)
    category: str = Field(min_length=1, max_length=64)
    color_name: str = Field(default="", max_length=32)
    color_rgb: Vec3
    pose: ObjectPose
    parts: list[Part] = Field(min_length=1, max_length=64)

    @field_validator("color_rgb")
    @classmethod
    def _color(cls, rgb: Vec3) -> Vec3:
        return _unit_color(rgb)


class Room(_Model):
    """A room: a simple polygon (counter-clockwise or not) on the floor with its type."""

    id: int = Field(ge=1)
    room_type: RoomType
    polygon_xy: list[Vec2] = Field(min_length=3, max_length=256)
    floor_color_rgb: Vec3 = (0.6, 0.55, 0.5)

    @field_validator("polygon_xy")
    @classmethod
    def _non_degenerate(cls, polygon: list[Vec2]) -> list[Vec2]:
        if abs(polygon_area(polygon)) < 1e-6:
            raise ValueError("a room polygon must enclose a non-zero area")
        return polygon

    @field_validator("floor_color_rgb")
    @classmethod
    def _color(cls, rgb: Vec3) -> Vec3:
        return _unit_color(rgb)

    @property
    def area_m2(self) -> float:
        return abs(polygon_area(self.polygon_xy))


class Wall(_Model):
    """A straight wall: a box from ``start_xy`` to ``end_xy`` (its centre line), from the floor up."""

    start_xy: Vec2
    end_xy: Vec2
    thickness_m: float = Field(default=0.1, gt=0.0, le=2.0)
    height_m: float = Field(default=2.5, gt=0.0, le=20.0)

    @model_validator(mode="after")
    def _has_length(self) -> Wall:
        if math.dist(self.start_xy, self.end_xy) < 1e-6:
            raise ValueError(f"a wall needs distinct ends, got {self.start_xy} twice")
        return self


class Door(_Model):
    """An opening between two rooms (the walls already have the gap; this records where it is)."""

    center_xy: Vec2
    width_m: float = Field(gt=0.0, le=10.0)
    axis: Literal["x", "y"] = Field(description="direction of the wall the door is in")
    room_ids: tuple[int, int]


class Scene(_Model):
    """A whole scene as stored in ``scene.json``."""

    format_version: int = SCENE_FORMAT_VERSION
    name: str = Field(default="scene", max_length=128)
    kind: Literal["house", "apartment", "custom"] = "custom"
    seed: int | None = None
    wall_height_m: float = Field(default=2.5, gt=0.0, le=20.0)
    ceiling: bool = True
    rooms: list[Room] = Field(min_length=1)
    walls: list[Wall] = Field(default_factory=list)
    doors: list[Door] = Field(default_factory=list)
    objects: list[SceneObject] = Field(default_factory=list)

    @field_validator("format_version")
    @classmethod
    def _version(cls, version: int) -> int:
        if version != SCENE_FORMAT_VERSION:
            raise ValueError(
                f"this simulator reads scene format version {SCENE_FORMAT_VERSION}, got {version}"
            )
        return version

    @model_validator(mode="after")
    def _references(self) -> Scene:
        for what, ids in (("room", [r.id for r in self.rooms]), ("object", [o.id for o in self.objects])):
            if len(set(ids)) != len(ids):
                dup = sorted({i for i in ids if ids.count(i) > 1})
                raise ValueError(f"{what} ids must be unique, repeated: {dup}")
        room_ids = {r.id for r in self.rooms}
        for door in self.doors:
            missing = [i for i in door.room_ids if i not in room_ids]
            if missing:
                raise ValueError(f"door at {door.center_xy} names unknown room ids {missing}")
        return self

    @property
    def area_m2(self) -> float:
        """Floor area: the sum of the room polygons."""
        return sum(r.area_m2 for r in self.rooms)

    def bounds_xy(self) -> tuple[Vec2, Vec2]:
        """Lower-left and upper-right corners of everything in the scene, in metres."""
        pts = [p for r in self.rooms for p in r.polygon_xy]
        for w in self.walls:
            pts.extend([w.start_xy, w.end_xy])
        arr = np.asarray(pts, dtype=np.float64)
        lo, hi = arr.min(axis=0), arr.max(axis=0)
        pad = max((w.thickness_m for w in self.walls), default=0.0)
        return (float(lo[0] - pad), float(lo[1] - pad)), (float(hi[0] + pad), float(hi[1] + pad))

    def object_by_id(self, object_id: int) -> SceneObject:
        for obj in self.objects:
            if obj.id == object_id:
                return obj
        raise KeyError(f"scene {self.name!r} has no object with id {object_id}")

    def categories(self) -> list[str]:
        """Categories present, sorted."""
        return sorted({o.category for o in self.objects})


def polygon_area(polygon: list[Vec2]) -> float:
    """Signed shoelace area (positive when counter-clockwise)."""
    arr = np.asarray(polygon, dtype=np.float64)
    x, y = arr[:, 0], arr[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


@dataclass(frozen=True)
class MeshData:
    """Vertices (N x 3 float64) and triangles (M x 3 int64) of a mesh part's file, as read."""

    vertices: np.ndarray
    triangles: np.ndarray


def save_scene(scene: Scene, directory: str | Path) -> Path:
    """Write ``scene.json`` into ``directory`` (created if needed); returns the file's path."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    path = out / SCENE_FILE
    path.write_text(scene.model_dump_json(indent=1) + "\n", encoding="utf-8")
    return path


def _scene_file(directory: str | Path) -> Path:
    path = Path(directory)
    return path / SCENE_FILE if path.is_dir() else path


def load_scene(directory: str | Path) -> Scene:
    """Read ``scene.json`` from a scene directory (or the file itself) or raise :class:`SceneFormatError`.

    The error says which file failed and, for validation errors, the location of each bad field
    inside the JSON document.
    """
    path = _scene_file(directory)
    if not path.is_file():
        raise SceneFormatError(f"no scene file at {path}")
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SceneFormatError(f"{path} is not valid JSON: {exc}") from exc
    try:
        scene = Scene.model_validate(document)
    except pydantic.ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in err['loc']) or '(top level)'}: {err['msg']}" for err in exc.errors()
        )
        raise SceneFormatError(f"{path} is not a valid scene: {problems}") from exc
    return scene


def mesh_files(scene: Scene) -> list[str]:
    """The mesh files the scene's parts name, sorted."""
    return sorted({p.mesh_file for o in scene.objects for p in o.parts if p.mesh_file is not None})


def load_meshes(scene: Scene, directory: str | Path) -> dict[str, MeshData]:
    """Read every mesh file the scene names (paths relative to the scene directory)."""
    root = _scene_file(directory).parent
    return {name: _read_mesh(root, name) for name in mesh_files(scene)}


def _read_mesh(root: Path, name: str) -> MeshData:
    import open3d as o3d

    file = (root / name).resolve()
    if root.resolve() not in file.parents:
        raise SceneFormatError(f"mesh file {name!r} lies outside the scene directory {root}")
    if not file.is_file():
        raise SceneFormatError(f"mesh file {name!r} named in {root / SCENE_FILE} does not exist")
    mesh = o3d.io.read_triangle_mesh(file)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    triangles = np.asarray(mesh.triangles, dtype=np.int64)
    if len(triangles) == 0 or not np.isfinite(vertices).all():
        raise SceneFormatError(f"mesh file {name!r} holds no triangles or has non-finite vertices")
    return MeshData(vertices=vertices, triangles=triangles)

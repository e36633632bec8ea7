"""Imported models to a :class:`~sage.common.scene.Scene`: objects with parts, walls, rooms.

**Which models are objects.** Every top-level model is labelled by its names
(:class:`~.labels.CategoryLabeler`). A nested model is its own object when its own names give it
a label; otherwise (and when it is "structure" by the word table inside a model of a known
category, such as a fridge's ``door``) it is part of its parent. Inside a model of unknown category
(a building model, say), links named like structure (``Wall_3``) are structure.

**Object frame.** The scene format puts an object's origin at the centre of its footprint at its
lowest point, turned by a yaw. The yaw is the model frame's heading; the footprint is the bounding
box of all its surfaces in that turned frame.

**Parts.** Boxes and cylinders that stand upright in the object frame (a box turned by multiples of
90 degrees, a cylinder with a vertical axis) stay exact box and cylinder parts. Everything else
(meshes, spheres, planes, tilted primitives) becomes mesh parts, one per colour, whose vertices are
written in the object frame; each mesh part's box is that mesh's bounding box, so the scene's
"mesh scaled into its box" rule leaves the vertices where they are.

**Structure** is sliced in the robot's height band into the 5 cm grid and extruded to wall boxes
(:mod:`.slicing`): the scene format has no structure meshes, so a wall is as exact as its cells.

**Rooms.** Room polygons from a layout file if given, else one room: the bounding rectangle of the
walls and objects (grown by ``open_margin_m`` when there are no walls) of ``default_room_type``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from sage.common.geometry.grid import GridGeometry
from sage.common.scene import MeshData, ObjectPose, Part, Room, Scene, SceneObject, Wall
from sage.scenes.importers.config import ImportConfig
from sage.scenes.importers.labels import (
    UNKNOWN_CATEGORY,
    CategoryLabeler,
    Label,
    is_structure_name,
    name_words,
)
from sage.scenes.importers.materials import nearest_color_name
from sage.scenes.importers.sdf import ImportedModel, ImportedVisual, ImportedWorld
from sage.scenes.importers.slicing import band_occupancy, fill_cavities, merge_cells, rectangle_walls
from sage.scenes.importers.surfaces import Rgb, Surface, area_weighted_color, merge
from sage.scenes.importers.transforms import yaw_frame, yaw_of

MAX_PARTS = 64
"""The scene format's limit of parts per object."""

MIN_PART_SIZE_M = 1e-3
"""Flat meshes (a picture, a plane) get this much thickness: scene parts need a positive size."""

AXIS_TOLERANCE = 1e-6
CEILING_WORDS = frozenset({"ceiling", "ceilings", "roof"})


@dataclass(frozen=True)
class ObjectRecord:
    """How one scene object came about, for the import report."""

    id: int
    name: str
    category: str
    method: str
    matched_name: str
    similarity: float | None
    reason: str


@dataclass(frozen=True)
class LabelRecord:
    """How one model (or nested model) was labelled, whatever became of it, for the import report."""

    element: str
    names: tuple[str, ...]
    label: Label


@dataclass
class AssembledScene:
    """A scene with the meshes its parts name (file name -> data) and what became of each model."""

    scene: Scene
    meshes: dict[str, MeshData]
    objects: list[ObjectRecord]
    structure: list[str] = field(default_factory=list)
    ignored: list[str] = field(default_factory=list)
    empty: list[str] = field(default_factory=list)
    labels: list[LabelRecord] = field(default_factory=list)


@dataclass
class _Group:
    """Visuals that become one object (or, for the structure group, the walls), with member names."""

    label: Label
    name: str
    T_world: np.ndarray
    visuals: list[ImportedVisual] = field(default_factory=list)
    members: list[str] = field(default_factory=list)


def assemble_world(
    world: ImportedWorld,
    labeler: CategoryLabeler,
    config: ImportConfig,
    rooms: Sequence[Room] = (),
    extra_objects: Sequence[tuple[SceneObject, ObjectRecord]] = (),
) -> AssembledScene:
    """The scene of an imported SDF world (see the module docstring); ``extra_objects`` are added
    after the world's objects (their ids are renumbered to follow)."""
    groups: list[_Group] = []
    structure = _Group(Label("structure", None, "table", ""), "structure", np.eye(4))
    ignored: list[str] = []
    labels: list[LabelRecord] = []
    for model in world.models:
        _walk(model, None, labeler, groups, structure, ignored, labels)
    objects: list[SceneObject] = []
    records: list[ObjectRecord] = []
    meshes: dict[str, MeshData] = {}
    empty: list[str] = []
    for group in groups:
        if not group.visuals:
            empty.append(group.name)
            continue
        obj, obj_meshes = build_object(
            len(objects) + 1, group.label.category or UNKNOWN_CATEGORY, group.T_world, group.visuals
        )
        objects.append(obj)
        meshes.update(obj_meshes)
        records.append(
            ObjectRecord(
                obj.id,
                group.name,
                obj.category,
                group.label.method,
                group.label.matched_name,
                group.label.similarity,
                group.label.reason,
            )
        )
    for obj, record in extra_objects:
        new_id = len(objects) + 1
        objects.append(obj.model_copy(update={"id": new_id}))
        records.append(
            ObjectRecord(
                new_id,
                record.name,
                record.category,
                record.method,
                record.matched_name,
                record.similarity,
                record.reason,
            )
        )
    surfaces = [s.transformed(v.T_world) for v in structure.visuals for s in v.surfaces]
    walls = structure_walls(surfaces, config)
    ceiling = any(CEILING_WORDS & set(name_words(_leaf_name(n))) for n in structure.members)
    scene = Scene(
        name=world.name[:128] or "imported",
        kind="custom",
        wall_height_m=config.wall_height_m,
        ceiling=ceiling,
        rooms=list(rooms) or [bounding_room(walls, objects, config)],
        walls=walls,
        objects=objects,
    )
    return AssembledScene(scene, meshes, records, structure.members, ignored, empty, labels)


def _walk(
    model: ImportedModel,
    parent: _Group | None,
    labeler: CategoryLabeler,
    groups: list[_Group],
    structure: _Group,
    ignored: list[str],
    labels: list[LabelRecord],
) -> None:
    names = model.names() or ["unnamed"]
    own = labeler.label(names)
    labels.append(LabelRecord(model.element, tuple(names), own))
    merged = parent is not None and (
        own.method == "unknown"
        or (own.kind == "structure" and own.method == "table" and _known_object(parent.label))
    )
    if own.kind == "ignore" and not merged:
        ignored.append(model.element)
        return
    if merged:
        assert parent is not None
        group = parent
    elif own.kind == "structure":
        group = structure
        structure.members.append(model.element)
    else:
        group = _Group(own, model.element, model.T_world)
        groups.append(group)
    for link in model.links:
        link_is_structure = (
            group is not structure and not _known_object(group.label) and is_structure_name(link.name)
        )
        if link_is_structure:
            structure.visuals.extend(link.visuals)
            structure.members.append(f"{model.element}/link[{link.name}]")
        else:
            group.visuals.extend(link.visuals)
    for child in model.models:
        _walk(child, group, labeler, groups, structure, ignored, labels)


def _leaf_name(element: str) -> str:
    """``world[w]/model[house]/link[Ceiling_1]`` -> ``Ceiling_1``."""
    return element.rsplit("[", 1)[-1].rstrip("]")


def _known_object(label: Label) -> bool:
    return label.kind == "object" and label.category != UNKNOWN_CATEGORY


def build_object(
    object_id: int, category: str, T_world_model: np.ndarray, visuals: Sequence[ImportedVisual]
) -> tuple[SceneObject, dict[str, MeshData]]:
    """One scene object of the given visuals, oriented by the model frame's yaw (see the module docstring)."""
    yaw = yaw_of(T_world_model)
    F = yaw_frame(float(T_world_model[0, 3]), float(T_world_model[1, 3]), 0.0, yaw)
    F_inv = np.linalg.inv(F)
    in_F = [(v, F_inv @ v.T_world) for v in visuals]
    surfaces_F = [[s.transformed(T) for s in v.surfaces] for v, T in in_F]
    points = np.concatenate([s.vertices for group in surfaces_F for s in group])
    lo, hi = points.min(axis=0), points.max(axis=0)
    center = np.array([(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, lo[2]])
    to_object = np.eye(4)
    to_object[:3, 3] = -center
    origin = F @ np.array([center[0], center[1], 0.0, 1.0])
    in_object = [
        [Surface(s.vertices - center, s.triangles, s.color_rgb) for s in group] for group in surfaces_F
    ]
    primitives = [_primitive_part(v, to_object @ T) for v, T in in_F]
    parts = [p for p in primitives if p is not None]
    groups = _by_color(
        [s for p, group in zip(primitives, in_object, strict=True) if p is None for s in group]
    )
    if len(parts) + len(groups) > MAX_PARTS:
        parts = []
        groups = _limit(_by_color([s for group in in_object for s in group]), MAX_PARTS)
    meshes: dict[str, MeshData] = {}
    for k, surface in enumerate(groups):
        name = f"meshes/object_{object_id:04d}_{k:02d}.ply"
        parts.append(_mesh_part(surface, name))
        meshes[name] = MeshData(vertices=surface.vertices, triangles=surface.triangles)
    color = _dominant_color(
        [(p.color_rgb, _primitive_area(p)) for p in parts if p.shape != "mesh"]
        + [(g.color_rgb, g.area_m2) for g in groups]
    )
    obj = SceneObject(
        id=object_id,
        category=category[:64],
        color_name=nearest_color_name(color),
        color_rgb=color,
        pose=ObjectPose(x_m=float(origin[0]), y_m=float(origin[1]), z_m=float(center[2]), yaw_rad=yaw),
        parts=parts,
    )
    return obj, meshes


def _primitive_part(visual: ImportedVisual, T_obj: np.ndarray) -> Part | None:
    """An exact box or cylinder part when the primitive stands upright in the object frame."""
    R = T_obj[:3, :3]
    color = visual.surfaces[0].color_rgb
    c = T_obj[:3, 3]
    if visual.primitive == "box":
        absolute = np.abs(R)
        if not np.allclose(absolute, np.round(absolute), atol=AXIS_TOLERANCE):
            return None
        size = np.round(absolute) @ np.asarray(visual.dims_m)
        return Part(
            shape="box",
            size_m=(float(size[0]), float(size[1]), float(size[2])),
            offset_m=(float(c[0]), float(c[1]), float(c[2] - size[2] / 2.0)),
            color_rgb=color,
        )
    if visual.primitive == "cylinder" and abs(abs(R[2, 2]) - 1.0) < AXIS_TOLERANCE:
        radius, length = visual.dims_m
        return Part(
            shape="cylinder",
            size_m=(2.0 * radius, 2.0 * radius, length),
            offset_m=(float(c[0]), float(c[1]), float(c[2] - length / 2.0)),
            color_rgb=color,
        )
    return None


def _mesh_part(surface: Surface, mesh_file: str) -> Part:
    lo, hi = surface.vertices.min(axis=0), surface.vertices.max(axis=0)
    size = np.maximum(hi - lo, MIN_PART_SIZE_M)
    return Part(
        shape="mesh",
        size_m=(float(size[0]), float(size[1]), float(size[2])),
        offset_m=(float((lo[0] + hi[0]) / 2.0), float((lo[1] + hi[1]) / 2.0), float(lo[2])),
        color_rgb=surface.color_rgb,
        mesh_file=mesh_file,
    )


def _by_color(surfaces: Sequence[Surface]) -> list[Surface]:
    """One surface per colour (to 1/255), largest area first."""
    buckets: dict[tuple[int, int, int], list[Surface]] = {}
    for s in surfaces:
        key = (round(s.color_rgb[0] * 255), round(s.color_rgb[1] * 255), round(s.color_rgb[2] * 255))
        buckets.setdefault(key, []).append(s)
    merged = [merge(group, group[0].color_rgb) for group in buckets.values()]
    return sorted(merged, key=lambda s: -s.area_m2)


def _limit(surfaces: list[Surface], count: int) -> list[Surface]:
    """At most ``count`` surfaces: the smallest ones beyond the limit merge in their mean colour."""
    if len(surfaces) <= count:
        return surfaces
    rest = surfaces[count - 1 :]
    return [*surfaces[: count - 1], merge(rest, area_weighted_color(rest))]


def _primitive_area(part: Part) -> float:
    w, d, h = part.size_m
    return 2.0 * (w * d + w * h + d * h) if part.shape == "box" else math.pi * w * (h + w / 2.0)


def _dominant_color(colored_areas: Sequence[tuple[Rgb | None, float]]) -> Rgb:
    """The colour covering the largest surface area (what a person would call the object's colour)."""
    areas: dict[Rgb, float] = {}
    for color, area in colored_areas:
        if color is not None:
            areas[color] = areas.get(color, 0.0) + area
    return max(areas, key=lambda c: areas[c])


def structure_walls(surfaces: Sequence[Surface], config: ImportConfig) -> list[Wall]:
    """Wall boxes of the structure's cells in the height band (see :mod:`.slicing`)."""
    in_band = []
    for s in surfaces:
        z = s.vertices[s.triangles][:, :, 2]
        keep = (z.max(axis=1) >= config.band_low_m) & (z.min(axis=1) <= config.band_high_m)
        if keep.any():
            in_band.append(Surface(s.vertices, s.triangles[keep], s.color_rgb))
    if not in_band:
        return []
    points = np.concatenate([s.vertices[np.unique(s.triangles)] for s in in_band])
    lo, hi = points[:, :2].min(axis=0), points[:, :2].max(axis=0)
    res = config.grid_resolution_m
    grid = GridGeometry.covering(
        (float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1])), res, margin_m=res
    )
    mask = fill_cavities(
        band_occupancy(grid, in_band, config.band_low_m, config.band_high_m), config.max_cavity_width_m / res
    )
    rects = merge_cells(mask, max(1, math.floor(config.max_wall_thickness_m / res + 1e-9)))
    return rectangle_walls(rects, grid.origin_xy, res, config.wall_height_m)


def bounding_room(walls: Sequence[Wall], objects: Sequence[SceneObject], config: ImportConfig) -> Room:
    """One room over the walls and objects (grown by ``open_margin_m`` when there are no walls)."""
    points: list[tuple[float, float]] = []
    for wall in walls:
        (x0, y0), (x1, y1) = wall.start_xy, wall.end_xy
        length = math.hypot(x1 - x0, y1 - y0)
        nx, ny = -(y1 - y0) / length * wall.thickness_m / 2.0, (x1 - x0) / length * wall.thickness_m / 2.0
        points.extend([(x0 + nx, y0 + ny), (x0 - nx, y0 - ny), (x1 + nx, y1 + ny), (x1 - nx, y1 - ny)])
    for obj in objects:
        c, s = math.cos(obj.pose.yaw_rad), math.sin(obj.pose.yaw_rad)
        for part in obj.parts:
            w, d = part.size_m[0] / 2.0, part.size_m[1] / 2.0
            for dx, dy in ((-w, -d), (w, -d), (w, d), (-w, d)):
                lx, ly = part.offset_m[0] + dx, part.offset_m[1] + dy
                points.append((obj.pose.x_m + c * lx - s * ly, obj.pose.y_m + s * lx + c * ly))
    if not points:
        raise ValueError("the import found no walls and no objects: there is nothing to make a scene of")
    arr = np.asarray(points)
    margin = 0.0 if walls else config.open_margin_m
    (x0, y0), (x1, y1) = arr.min(axis=0) - margin, arr.max(axis=0) + margin
    polygon = [(float(x0), float(y0)), (float(x1), float(y0)), (float(x1), float(y1)), (float(x0), float(y1))]
    return Room(id=1, room_type=config.default_room_type, polygon_xy=polygon)

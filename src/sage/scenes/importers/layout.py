"""Layout files: objects placed as labelled boxes and room polygons, for ``import-map`` (and
optionally ``import-sdf``).

The file is JSON: either a list of objects, or ``{"objects": [...], "rooms": [...]}``::

    {"objects": [{"category": "bed", "x": 2.0, "y": 1.5, "yaw": 1.57,
                  "size": [1.6, 2.0, 0.55], "color": [0.9, 0.9, 0.9]}],
     "rooms": [{"room_type": "bedroom", "polygon": [[0, 0], [4, 0], [4, 3], [0, 3]]}]}

Positions are metres in the map frame; ``yaw`` is radians; ``size`` is ``[x, y, z]`` of the box
in the object's own frame before the yaw turns it (default: the middle of the category's typical
sizes); ``z`` (default 0) lifts the box's bottom off the floor; ``color`` is RGB in [0, 1] (default:
the category's usual first colour, else grey). A category that is not one of the simulator's is
mapped like a model name (word table, then text embedding); one that maps to nothing is kept as
written, since the user chose it.
"""

from __future__ import annotations

import pydantic
from pydantic import BaseModel, ConfigDict, Field, field_validator

from sage.common.scene import ObjectPose, Part, Room, RoomType, SceneObject
from sage.scenes.categories import CATEGORIES, COLORS
from sage.scenes.importers.assemble import ObjectRecord
from sage.scenes.importers.labels import UNKNOWN_CATEGORY, CategoryLabeler
from sage.scenes.importers.materials import DEFAULT_COLOR_RGB, nearest_color_name
from sage.scenes.importers.problems import ProblemLog

Vec3 = tuple[float, float, float]


class _Entry(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class LayoutObject(_Entry):
    category: str = Field(min_length=1, max_length=64)
    name: str | None = Field(default=None, max_length=128)
    x: float
    y: float
    z: float = 0.0
    yaw: float = 0.0
    size: Vec3 | None = None
    color: Vec3 | None = None

    @field_validator("size")
    @classmethod
    def _positive(cls, size: Vec3 | None) -> Vec3 | None:
        if size is not None and not all(s > 0.0 for s in size):
            raise ValueError(f"size is [x, y, z] in metres, all positive, got {list(size)}")
        return size

    @field_validator("color")
    @classmethod
    def _unit(cls, color: Vec3 | None) -> Vec3 | None:
        if color is not None and not all(0.0 <= c <= 1.0 for c in color):
            raise ValueError(f"color is RGB with each value in [0, 1], got {list(color)}")
        return color


class LayoutRoom(_Entry):
    room_type: RoomType
    polygon: list[tuple[float, float]] = Field(min_length=3, max_length=256)


class Layout(_Entry):
    objects: list[LayoutObject] = Field(default_factory=list)
    rooms: list[LayoutRoom] = Field(default_factory=list)


def parse_layout(document: object, source: str) -> Layout:
    """A layout from parsed JSON (a list of objects, or a mapping with ``objects`` and ``rooms``)."""
    try:
        return Layout.model_validate({"objects": document} if isinstance(document, list) else document)
    except pydantic.ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in err['loc']) or '(top level)'}: {err['msg']}" for err in exc.errors()
        )
        raise ValueError(f"{source} is not a valid layout: {problems}") from exc


def layout_rooms(layout: Layout) -> list[Room]:
    """The layout's rooms as scene rooms, numbered from 1 in file order."""
    return [Room(id=k + 1, room_type=r.room_type, polygon_xy=r.polygon) for k, r in enumerate(layout.rooms)]


def layout_objects(
    layout: Layout, labeler: CategoryLabeler, problems: ProblemLog, source: str, first_id: int = 1
) -> list[tuple[SceneObject, ObjectRecord]]:
    """The layout's objects as one-box scene objects, with how each category was decided."""
    out = []
    for k, entry in enumerate(layout.objects):
        object_id = first_id + k
        category, method, similarity, reason = _category(entry.category, labeler)
        element = f"objects[{k}]"
        if method == "kept":
            problems.warning(
                source, element, f"category {entry.category!r} is not one of the simulator's; kept as written"
            )
        size = entry.size or _typical_size(category)
        if size is None:
            problems.error(
                source, element, f"category {entry.category!r} has no typical size: give 'size': [x, y, z]"
            )
            continue
        color = entry.color or _typical_color(category)
        obj = SceneObject(
            id=object_id,
            category=category,
            color_name=nearest_color_name(color),
            color_rgb=color,
            pose=ObjectPose(x_m=entry.x, y_m=entry.y, z_m=entry.z, yaw_rad=entry.yaw),
            parts=[Part(shape="box", size_m=size)],
        )
        name = entry.name or f"{element}:{entry.category}"
        out.append((obj, ObjectRecord(object_id, name, category, method, entry.category, similarity, reason)))
    return out


def _category(written: str, labeler: CategoryLabeler) -> tuple[str, str, float | None, str]:
    """(category, how it was decided, similarity, why) for a category as the user wrote it."""
    if written in labeler.categories:
        return written, "given", None, "a simulator category, as written in the objects file"
    label = labeler.label([written])
    if label.kind == "object" and label.category is not None and label.category != UNKNOWN_CATEGORY:
        return label.category, label.method, label.similarity, label.reason
    return written, "kept", label.similarity, f"kept as written ({label.reason})"


def _typical_size(category: str) -> Vec3 | None:
    if category not in CATEGORIES:
        return None
    (w0, w1), (d0, d1), (h0, h1) = CATEGORIES[category].size_range_m
    return (round((w0 + w1) / 2, 3), round((d0 + d1) / 2, 3), round((h0 + h1) / 2, 3))


def _typical_color(category: str) -> Vec3:
    return COLORS[CATEGORIES[category].colors[0]] if category in CATEGORIES else DEFAULT_COLOR_RGB

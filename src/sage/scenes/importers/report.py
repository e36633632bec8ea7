"""The import report: what became of each model, which objects the robot can reach, what went wrong.

Reachability is judged on the simulator's own ground truth (:class:`~sage.services.sim.ground_truth.
GroundTruth`: the scene's geometry within the base's body height, inflated by the base radius), so
"reachable" here means reachable in the simulator: the base can drive, inside the largest navigable
region (where the simulator puts the robot), to a cell from which the object's footprint is at most
``reach_distance_m`` away **by a geodesic path** on the grid: through free cells, around walls, never
through them. An object behind a thin wall is not reachable from the wall's other side.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict
from scipy import ndimage

from sage.common.scene import MeshData, Scene
from sage.scenes.importers.assemble import AssembledScene
from sage.scenes.importers.config import ImportConfig
from sage.scenes.importers.problems import ImportProblem
from sage.services.sim.config import BaseConfig, GroundTruthConfig
from sage.services.sim.ground_truth import GroundTruth
from sage.services.sim.navgrid import components, grid_graph


class _Record(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ObjectEntry(_Record):
    id: int
    name: str
    category: str
    label_method: str
    matched_name: str
    similarity: float | None
    label_reason: str
    reachable: bool
    path_m: float | None
    """Geodesic distance (free cells, around walls) from the robot's navigable region to the
    object's footprint; reachable when at most ``reach_distance_m``; None when no path exists."""


class LabelEntry(_Record):
    """How one model of the world was labelled, whether it became an object, structure or nothing."""

    element: str
    names: list[str]
    kind: str
    category: str | None
    method: str
    reason: str


class ProblemEntry(_Record):
    severity: Literal["error", "warning"]
    file: str
    element: str
    message: str


class ImportReport(_Record):
    """Written as ``import_report.json`` next to ``scene.json``."""

    source: str
    importer: Literal["sdf", "ros_map"]
    objects: list[ObjectEntry]
    labels: list[LabelEntry]
    unreachable_ids: list[int]
    structure: list[str]
    ignored: list[str]
    without_geometry: list[str]
    walls: int
    navigable_area_m2: float
    problems: list[ProblemEntry]


def reachable_objects(
    scene: Scene, meshes: Mapping[str, MeshData], config: ImportConfig, base: BaseConfig | None = None
) -> tuple[dict[int, float], float]:
    """Each object's geodesic distance from the robot's navigable region (see the module docstring;
    ``inf`` where none), and that region's area (m²)."""
    truth = GroundTruth(
        scene,
        GroundTruthConfig(resolution_m=config.grid_resolution_m, success_distance_m=config.reach_distance_m),
        base or BaseConfig(),
        meshes,
    )
    labels, count = components(truth.navigable)
    if count == 0:
        return {o.id: math.inf for o in scene.objects}, 0.0
    largest_label = 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    largest = labels == largest_label
    free = np.where(truth.obstacles, np.inf, 1.0)
    graph = grid_graph(truth.grid.shape)
    res = truth.grid.resolution_m
    distances = {}
    for o in scene.objects:
        footprint = truth.footprint_mask([o.id])
        # the free cells touching the footprint: a path ends there, at the object's side
        edge = ndimage.binary_dilation(footprint, structure=np.ones((3, 3), dtype=bool)) & ~truth.obstacles
        field, _ = graph.shortest(free, np.flatnonzero(edge), res)
        # half a cell for the step from the edge cell's centre to the footprint
        reach = field[largest]
        distances[o.id] = (
            float(reach.min()) + res / 2.0 if reach.size and np.isfinite(reach).any() else math.inf
        )
    return distances, float(largest.sum() * res**2)


def build_report(
    source: str,
    importer: Literal["sdf", "ros_map"],
    assembled: AssembledScene,
    reach_m: Mapping[int, float],
    reach_distance_m: float,
    navigable_area_m2: float,
    problems: Sequence[ImportProblem],
) -> ImportReport:
    """The report of an assembled scene; ``reach_m`` is :func:`reachable_objects`' distances."""
    objects = [
        ObjectEntry(
            id=r.id,
            name=r.name,
            category=r.category,
            label_method=r.method,
            matched_name=r.matched_name,
            similarity=None if r.similarity is None else round(r.similarity, 4),
            label_reason=r.reason,
            reachable=reach_m.get(r.id, math.inf) <= reach_distance_m,
            path_m=round(reach_m[r.id], 3) if math.isfinite(reach_m.get(r.id, math.inf)) else None,
        )
        for r in assembled.objects
    ]
    labels = [
        LabelEntry(
            element=record.element,
            names=list(record.names),
            kind=record.label.kind,
            category=record.label.category,
            method=record.label.method,
            reason=record.label.reason,
        )
        for record in assembled.labels
    ]
    return ImportReport(
        source=source,
        importer=importer,
        objects=objects,
        labels=labels,
        unreachable_ids=[o.id for o in objects if not o.reachable],
        structure=assembled.structure,
        ignored=assembled.ignored,
        without_geometry=assembled.empty,
        walls=len(assembled.scene.walls),
        navigable_area_m2=round(navigable_area_m2, 3),
        problems=[
            ProblemEntry(severity=p.severity, file=p.file, element=p.element, message=p.message)
            for p in problems
        ],
    )

"""The import report: what became of each model, which objects the robot can reach, what went wrong.

Reachability is judged on the simulator's own ground truth (:class:`~sage.services.sim.ground_truth.
GroundTruth`: the scene's geometry within the base's body height, inflated by the base radius), so
"reachable" here means reachable in the simulator: some navigable cell of the largest navigable
region (where the simulator puts the robot) lies within ``reach_distance_m`` of the object's
footprint, the evaluation's success distance.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict

from sage.common.scene import MeshData, Scene
from sage.scenes.importers.assemble import AssembledScene
from sage.scenes.importers.config import ImportConfig
from sage.scenes.importers.problems import ImportProblem
from sage.services.sim.config import BaseConfig, GroundTruthConfig
from sage.services.sim.ground_truth import GroundTruth
from sage.services.sim.navgrid import components


class _Record(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ObjectEntry(_Record):
    id: int
    name: str
    category: str
    label_method: str
    matched_name: str
    similarity: float | None
    reachable: bool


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
    unreachable_ids: list[int]
    structure: list[str]
    ignored: list[str]
    without_geometry: list[str]
    walls: int
    navigable_area_m2: float
    problems: list[ProblemEntry]


def reachable_objects(
    scene: Scene, meshes: Mapping[str, MeshData], config: ImportConfig, base: BaseConfig | None = None
) -> tuple[dict[int, bool], float]:
    """Which objects the base can get within ``reach_distance_m`` of, and the navigable area (m²)."""
    truth = GroundTruth(
        scene,
        GroundTruthConfig(resolution_m=config.grid_resolution_m, success_distance_m=config.reach_distance_m),
        base or BaseConfig(),
        meshes,
    )
    labels, count = components(truth.navigable)
    if count == 0:
        return {o.id: False for o in scene.objects}, 0.0
    largest_label = 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    largest = labels == largest_label
    cell_m2 = truth.grid.resolution_m**2
    reach = {o.id: bool((truth.success_mask([o.id]) & largest).any()) for o in scene.objects}
    return reach, float(largest.sum() * cell_m2)


def build_report(
    source: str,
    importer: Literal["sdf", "ros_map"],
    assembled: AssembledScene,
    reach: Mapping[int, bool],
    navigable_area_m2: float,
    problems: Sequence[ImportProblem],
) -> ImportReport:
    objects = [
        ObjectEntry(
            id=r.id,
            name=r.name,
            category=r.category,
            label_method=r.method,
            matched_name=r.matched_name,
            similarity=None if r.similarity is None else round(r.similarity, 4),
            reachable=reach.get(r.id, False),
        )
        for r in assembled.objects
    ]
    return ImportReport(
        source=source,
        importer=importer,
        objects=objects,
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

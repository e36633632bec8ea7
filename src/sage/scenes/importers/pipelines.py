"""The two imports end to end: read the inputs, build the scene, judge reachability, report.

These are what the command line runs and what tests and other programs call; they return the scene
(with its meshes) and the report, and write nothing unless :func:`~.files.write_scene` is called.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from sage.scenes.categories import CATEGORIES
from sage.scenes.importers.assemble import AssembledScene, assemble_world
from sage.scenes.importers.config import ImportConfig
from sage.scenes.importers.files import read_label_overrides, read_layout, read_map
from sage.scenes.importers.labels import CategoryLabeler, TextEncoderLike
from sage.scenes.importers.layout import Layout, layout_objects, layout_rooms
from sage.scenes.importers.problems import ProblemLog
from sage.scenes.importers.report import ImportReport, build_report, reachable_objects
from sage.scenes.importers.rosmap import map_occupancy, map_scene, unknown_grey_warning
from sage.scenes.importers.sdf import read_world

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ImportResult:
    assembled: AssembledScene
    report: ImportReport


def model_search_path(model_dirs: Sequence[Path], environ: Mapping[str, str]) -> list[Path]:
    """Where ``model://NAME`` is looked for: the given folders, then ``GAZEBO_MODEL_PATH``'s, in order."""
    from_env = [Path(p) for p in environ.get("GAZEBO_MODEL_PATH", "").split(os.pathsep) if p]
    return [*model_dirs, *from_env]


def make_labeler(
    config: ImportConfig, labels_file: Path | None, encoder: TextEncoderLike | None = None
) -> CategoryLabeler:
    """The labeller over the simulator's categories, with the user's overrides if a file is given."""
    if encoder is None:
        from sage.common.text_encoder import shared_text_encoder

        encoder = shared_text_encoder()
    overrides = read_label_overrides(labels_file) if labels_file is not None else []
    return CategoryLabeler(
        list(CATEGORIES), encoder, config.similarity_floor, overrides, config.similarity_margin
    )


def import_sdf(
    world_file: Path,
    model_paths: Sequence[Path],
    config: ImportConfig,
    labeler: CategoryLabeler,
    layout_file: Path | None = None,
    keep_going: bool = False,
) -> ImportResult:
    """An SDF world as a scene; raises :class:`~.problems.SceneImportError` on the first error
    unless ``keep_going``."""
    problems = ProblemLog(keep_going=keep_going)
    world = read_world(world_file, model_paths, problems)
    layout = read_layout(layout_file) if layout_file is not None else Layout()
    extra = layout_objects(layout, labeler, problems, str(layout_file))
    assembled = assemble_world(world, labeler, config, layout_rooms(layout), extra)
    return _finish(str(world_file), "sdf", assembled, config, problems)


def import_map(
    map_file: Path,
    config: ImportConfig,
    labeler: CategoryLabeler,
    layout_file: Path | None = None,
    keep_going: bool = False,
) -> ImportResult:
    """A ROS map_server floor plan with a layout file's objects and rooms as a scene."""
    problems = ProblemLog(keep_going=keep_going)
    meta, value, alpha = read_map(map_file)
    warning = unknown_grey_warning(value, alpha, meta)
    if warning is not None:
        problems.warning(str(map_file), *warning)
    layout = read_layout(layout_file) if layout_file is not None else Layout()
    objects = layout_objects(layout, labeler, problems, str(layout_file))
    assembled = map_scene(
        map_occupancy(value, alpha, meta), meta, config, map_file.stem, objects, layout_rooms(layout)
    )
    return _finish(str(map_file), "ros_map", assembled, config, problems)


def _finish(
    source: str,
    importer: Literal["sdf", "ros_map"],
    assembled: AssembledScene,
    config: ImportConfig,
    problems: ProblemLog,
) -> ImportResult:
    reach_m, area = reachable_objects(assembled.scene, assembled.meshes, config)
    for record in assembled.objects:
        if reach_m[record.id] > config.reach_distance_m:
            log.warning(
                "object %d (%s, %s) is not reachable: the robot's region comes %.2f m from it by the "
                "shortest path around walls, more than %.2f m",
                record.id,
                record.name,
                record.category,
                reach_m[record.id],
                config.reach_distance_m,
            )
    report = build_report(
        source, importer, assembled, reach_m, config.reach_distance_m, area, problems.problems
    )
    return ImportResult(assembled, report)

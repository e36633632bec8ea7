"""``sage sim import-sdf`` and ``sage sim import-map``: existing worlds and maps as simulator scenes."""

from __future__ import annotations

import argparse
import logging
import os
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)


def add_commands(subparsers: Any) -> None:
    """Register ``import-sdf`` and ``import-map`` on an argparse sub-parser collection."""
    sdf = subparsers.add_parser(
        "import-sdf",
        help="import a Gazebo SDF world (1.4 to 1.7) as a scene",
        description="Import a Gazebo SDF world: models, includes of model:// URIs, meshes (.dae, .obj, .stl) "
        "and primitives become labelled objects; walls, floors, doors and windows become structure.",
    )
    sdf.add_argument("world", type=Path, help="the .world or .sdf file")
    sdf.add_argument(
        "--models",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help="model folder searched for model://NAME before GAZEBO_MODEL_PATH (repeatable, in order)",
    )
    sdf.add_argument(
        "--layout", type=Path, help="JSON with extra objects and room polygons (see docs/scene-import.md)"
    )
    _common(sdf)
    sdf.set_defaults(func=cmd_import_sdf)

    ros = subparsers.add_parser(
        "import-map",
        help="import a ROS map_server floor plan (YAML + PGM) with objects as a scene",
        description="Import a ROS map_server map: occupied cells become walls, objects from a JSON list "
        "become labelled boxes, rooms come from polygons in the JSON or are one room.",
    )
    ros.add_argument("map", type=Path, help="the map_server YAML file")
    ros.add_argument(
        "--objects", type=Path, help="JSON list of objects, or {'objects': [...], 'rooms': [...]}"
    )
    ros.add_argument(
        "--unknown-cells",
        choices=["solid", "free", "unknown"],
        help="what unknown map cells become: solid walls, free floor, or unknown (no wall and no floor: "
        "the robot never drives there and sees nothing there) (default: solid)",
    )
    _common(ros)
    ros.set_defaults(func=cmd_import_map)


def _common(parser: argparse.ArgumentParser) -> None:
    from sage.common.scene import ROOM_TYPES
    from sage.scenes.importers.config import ImportConfig

    defaults = ImportConfig()
    parser.add_argument("--out", type=Path, required=True, metavar="SCENE", help="scene folder to write")
    parser.add_argument("--labels", type=Path, help="YAML or JSON mapping model names or globs to categories")
    parser.add_argument(
        "--keep-going", action="store_true", help="skip what cannot be imported and report it"
    )
    parser.add_argument(
        "--wall-height-m", type=float, help=f"height walls are extruded to (default {defaults.wall_height_m})"
    )
    parser.add_argument(
        "--similarity-floor",
        type=float,
        help=f"least name-to-category embedding similarity (default {defaults.similarity_floor})",
    )
    parser.add_argument(
        "--similarity-margin",
        type=float,
        help="how much the nearest category must beat the second by, else the model stays 'object' "
        f"(default {defaults.similarity_margin})",
    )
    parser.add_argument(
        "--room-type",
        choices=ROOM_TYPES,
        help=f"type of the single room when no polygons are given (default {defaults.default_room_type})",
    )


def _config(args: argparse.Namespace, **extra: object) -> Any:
    """The import config: its defaults, overridden by the options given on the command line."""
    from sage.scenes.importers.config import ImportConfig

    given = {
        "wall_height_m": args.wall_height_m,
        "similarity_floor": args.similarity_floor,
        "similarity_margin": args.similarity_margin,
        "default_room_type": args.room_type,
        **extra,
    }
    return ImportConfig.model_validate({k: v for k, v in given.items() if v is not None})


def _run(args: argparse.Namespace, importer: str) -> int:
    from pydantic import ValidationError

    from sage.scenes.importers.files import REPORT_FILE, write_scene
    from sage.scenes.importers.pipelines import import_map, import_sdf, make_labeler, model_search_path
    from sage.scenes.importers.problems import SceneImportError

    try:
        if importer == "sdf":
            config = _config(args)
            labeler = make_labeler(config, args.labels)
            paths = model_search_path(args.models, os.environ)
            result = import_sdf(args.world, paths, config, labeler, args.layout, args.keep_going)
        else:
            config = _config(args, unknown_cells=args.unknown_cells)
            labeler = make_labeler(config, args.labels)
            result = import_map(args.map, config, labeler, args.objects, args.keep_going)
        scene_file = write_scene(result.assembled, result.report, args.out)
    except (SceneImportError, ValidationError, ValueError, OSError) as exc:
        log.error("%s", exc)
        return 1
    report = result.report
    print(
        f"{scene_file}: {len(report.objects)} objects ({len(report.unreachable_ids)} unreachable), "
        f"{report.walls} walls, {report.navigable_area_m2:.1f} m² navigable, {len(report.problems)} problems; "
        f"report in {args.out / REPORT_FILE}"
    )
    return 0


def cmd_import_sdf(args: argparse.Namespace) -> int:
    return _run(args, "sdf")


def cmd_import_map(args: argparse.Namespace) -> int:
    return _run(args, "map")

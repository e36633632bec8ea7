"""``sage sim ...``: generate scenes, draw them, benchmark the simulator."""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

log = logging.getLogger(__name__)


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Register ``generate``, ``show`` and ``bench`` under the caller's ``sim`` command."""
    gen = subparsers.add_parser(
        "generate", help="generate a furnished home from a seed into a scene directory"
    )
    gen.add_argument("--seed", type=int, required=True, help="random seed (same seed, same scene)")
    gen.add_argument("--out", type=Path, required=True, help="scene directory to write scene.json into")
    gen.add_argument("--rooms", type=int, default=None, help="number of rooms (default: drawn from 3 to 8)")
    gen.add_argument("--picture", type=Path, default=None, help="also write a top-down PNG here")
    gen.set_defaults(func=_generate)

    show = subparsers.add_parser("show", help="draw a scene from above (rooms, walls, objects, trajectory)")
    show.add_argument("scene", type=Path, help="scene directory (or its scene.json)")
    show.add_argument("--out", type=Path, required=True, help="PNG file to write")
    show.add_argument("--trajectory", type=Path, default=None, help="JSON file with a list of [x, y] points")
    show.add_argument("--no-labels", action="store_true", help="leave out the object labels")
    show.set_defaults(func=_show)

    bench = subparsers.add_parser("bench", help="measure rendering, scene generation and sim-time speed")
    from sage.bench import sim as sim_bench

    sim_bench.add_arguments(bench)
    bench.add_argument("--json", action="store_true", help="print the results as JSON")
    bench.set_defaults(func=_bench)


def _generate(args: argparse.Namespace) -> int:
    from sage.common.scene import save_scene
    from sage.scenes.drawing import save_top_down
    from sage.scenes.generator import generate_scene

    try:
        scene = generate_scene(args.seed, num_rooms=args.rooms)
    except ValueError as exc:
        log.error("%s", exc)
        return 2
    path = save_scene(scene, args.out)
    if args.picture is not None:
        save_top_down(scene, args.picture)
    print(
        f"{path}: {scene.kind}, {len(scene.rooms)} rooms, {scene.area_m2:.1f} m², "
        f"{len(scene.objects)} objects in {len(scene.categories())} categories"
    )
    return 0


def _show(args: argparse.Namespace) -> int:
    from sage.common.scene import SceneFormatError, load_meshes, load_scene
    from sage.scenes.drawing import load_trajectory, save_top_down

    try:
        scene = load_scene(args.scene)
        meshes = load_meshes(scene, args.scene)
        trajectory = load_trajectory(args.trajectory) if args.trajectory is not None else None
    except (SceneFormatError, ValueError) as exc:
        log.error("%s", exc)
        return 2
    print(save_top_down(scene, args.out, trajectory, meshes, labels=not args.no_labels))
    return 0


def _bench(args: argparse.Namespace) -> int:
    from sage.bench import sim as sim_bench

    results = sim_bench.run(args)
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        for key, value in results.items():
            print(f"{key}: {value}")
    return 0

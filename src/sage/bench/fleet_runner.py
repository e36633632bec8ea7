"""The synchronous fleet runner (:mod:`sage.fleet_runner`): what a robot-step of the whole stack costs.

One query per fleet size ``N`` (1 to ``--robots``) on one generated home: every robot searches for a
target the home does not hold (``--prompt``), so every robot runs every stage until the time limit,
the worst case of a query. A robot-step is one robot's stages (camera, scorer, detector, the shared
memory, coordinator) in one 0.1 s step plus its share of the fleet's messages and ``SimFleet.step``.
The single-robot runner (:class:`~sage.runner.SyncRunner`) on the same home and seed is the baseline.
Wall and CPU milliseconds per robot-step, and sim seconds per CPU second for the fleet; CPU figures
beside the wall-clock ones, since the machine is shared (the load average is reported).
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

from sage.bench.arguments import count_in


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robots", type=count_in(1, 8), default=3, help="largest fleet (default 3)")
    parser.add_argument(
        "--sim-seconds", type=float, default=20.0, help="time limit of each query (default 20)"
    )
    parser.add_argument("--scene-seed", type=int, default=0, help="generated home (default 0)")
    parser.add_argument(
        "--prompt", default="piano", help="target searched for; one the home lacks (default piano)"
    )
    parser.add_argument(
        "--renderer",
        choices=("raster", "raycast"),
        default="raster",
        help="camera backend (default raster, as the experiments use)",
    )


def _figures(wall_s: float, cpu_s: float, sim_s: float, robots: int, path_m: float) -> dict[str, Any]:
    steps = round(sim_s / 0.1)
    return {
        "robot_steps": steps * robots,
        "wall_ms_per_robot_step": round(1000.0 * wall_s / (steps * robots), 2),
        "cpu_ms_per_robot_step": round(1000.0 * cpu_s / (steps * robots), 2),
        "sim_s_per_cpu_s": round(sim_s / cpu_s, 2),
        "path_m": round(path_m, 1),
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    from sage.fleet_runner import FleetRunner, build_fleet_cores
    from sage.runner import SyncRunner
    from sage.scenes.generator import generate_scene
    from sage.services.sim.config import FleetConfig
    from sage.stack import StackConfig, build_cores

    scene = generate_scene(args.scene_seed)
    present = {o.category for o in scene.objects}
    if args.prompt in present:
        raise ValueError(f"home {args.scene_seed} holds a {args.prompt}; give a --prompt it lacks")
    config = StackConfig.model_validate(
        {"sim": {"renderer": args.renderer}, "coordinator": {"fleet": {"enabled": True}}}
    )
    load = os.getloadavg()[0]
    solo = SyncRunner(build_cores(config, scene, seed=0))
    solo.run_query(args.prompt, time_limit_s=0.5)  # the text encoder and the first frames, untimed
    wall, cpu = time.perf_counter(), time.process_time()
    run = solo.run_query(args.prompt, time_limit_s=args.sim_seconds)
    result: dict[str, Any] = {
        "scene_seed": args.scene_seed,
        "renderer": args.renderer,
        "sync_runner": _figures(
            time.perf_counter() - wall, time.process_time() - cpu, run.sim_time_s, 1, run.path_length_m
        ),
    }
    for n in range(1, args.robots + 1):
        robots = [f"robot{i}" for i in range(n)]
        runner = FleetRunner(build_fleet_cores(config, scene, 0, FleetConfig(robots=robots)))
        runner.run_query(args.prompt, time_limit_s=0.5)
        wall, cpu = time.perf_counter(), time.process_time()
        fleet_run = runner.run_query(args.prompt, time_limit_s=args.sim_seconds)
        result[f"{n}_robots"] = _figures(
            time.perf_counter() - wall,
            time.process_time() - cpu,
            fleet_run.sim_time_s,
            n,
            fleet_run.total_path_length_m,
        )
    result["load_average"] = [round(load, 2), round(os.getloadavg()[0], 2)]
    return result

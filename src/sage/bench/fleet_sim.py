"""Several robots in one simulator (:mod:`sage.services.sim.fleet`): what seeing the others costs.

* **camera**: the overlay of ``k`` other robots standing in view (1 to 5 m ahead, inside the field of
  view) on one 320x240 frame, and the whole ``render_rgbd`` with them and alone at the same pose
  (median over frames, both camera backends' images are overlaid alike; this uses the ray caster).
* **lidar**: one scan into the map with ``k`` others in range, and alone.
* **loop**: ``N`` robots driving to random goals in lock-step, ``step(0.1)`` with a frame rendered for
  every robot every step (camera 10 Hz each): sim seconds per wall second for the fleet, and wall and
  CPU milliseconds per robot-step.

CPU-time figures beside the wall-clock ones, as in ``sage bench sim``, since the machine is shared.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from sage.bench.arguments import count_in

if TYPE_CHECKING:
    from sage.services.sim.fleet import SimFleet


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--others", type=count_in(1, 15), default=3, help="most other robots in view (default 3)"
    )
    parser.add_argument(
        "--robots", type=count_in(1, 16), default=3, help="largest fleet of the loop (default 3)"
    )
    parser.add_argument("--frames", type=int, default=40, help="frames per camera measurement")
    parser.add_argument("--sim-seconds", type=float, default=20.0, help="sim time of each loop")
    parser.add_argument("--scene-seed", type=int, default=0, help="generated home")


def _median_ms(samples: list[float]) -> float:
    return round(1000.0 * statistics.median(samples), 3)


def _in_view(fleet: SimFleet, others: int) -> dict[str, tuple[float, float, float]]:
    """Robot 0's seeded pose and ``others`` navigable poses 1 to 5 m ahead of it, inside its view."""
    core = fleet.robots["robot0"]
    x, y, yaw = core.base_pose()
    half_fov = math.radians(core.config.camera.hfov_deg) / 2.0 - 0.1
    poses = {"robot0": (x, y, yaw)}
    rng = np.random.default_rng(0)
    for _ in range(5000):
        if len(poses) > others:
            break
        r, a = rng.uniform(1.0, 5.0), yaw + rng.uniform(-half_fov, half_fov)
        px, py = x + r * math.cos(a), y + r * math.sin(a)
        apart = all(math.dist((px, py), p[:2]) > 0.6 for p in poses.values())
        if apart and not core.ground_truth.collides(px, py):
            poses[f"robot{len(poses)}"] = (px, py, 0.0)
    return poses


def _fleet(scene: Any, robots: list[str], poses: dict[str, tuple[float, float, float]] | None) -> SimFleet:
    from sage.services.sim.config import FleetConfig, SimConfig
    from sage.services.sim.fleet import SimFleet

    fleet = FleetConfig(robots=robots, start_poses=poses or {})
    return SimFleet(scene, SimConfig(), 0, robots, fleet)


def _camera_and_lidar(scene: Any, others: int, frames: int) -> dict[str, Any]:
    probe = _fleet(scene, [f"robot{i}" for i in range(others + 1)], None)
    placed = _in_view(probe, others)
    results: dict[str, Any] = {}
    alone = _fleet(scene, ["robot0"], {"robot0": placed["robot0"]}).robots["robot0"]
    for k in range(len(placed)):
        ids = list(placed)[: k + 1]
        core = alone if k == 0 else _fleet(scene, ids, {i: placed[i] for i in ids}).robots["robot0"]
        T = core.camera_pose()
        images = core.renderer.render(T)
        render, overlay, scan = [], [], []
        for _ in range(frames):
            t0 = time.perf_counter()
            core.render_rgbd()
            render.append(time.perf_counter() - t0)
            if core.neighbours is not None:
                t0 = time.perf_counter()
                core.neighbours.overlay(images, T)
                overlay.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            core.update_map()
            scan.append(time.perf_counter() - t0)
        results[f"{k}_others"] = {
            "render_rgbd_ms": _median_ms(render),
            "overlay_ms": _median_ms(overlay) if overlay else 0.0,
            "scan_into_map_ms": _median_ms(scan),
        }
    return results


def _loop(scene: Any, robots: int, sim_seconds: float) -> dict[str, Any]:
    fleet = _fleet(scene, [f"robot{i}" for i in range(robots)], None)
    cores = fleet.robots
    actions = {robot: core.goto(*core.random_pose()[:2]) for robot, core in cores.items()}
    wall, cpu = time.perf_counter(), time.process_time()
    while fleet.time_s < sim_seconds:
        fleet.step(0.1)
        for robot, core in cores.items():
            core.render_rgbd()
            if core.action_status(actions[robot]).done:
                actions[robot] = core.goto(*core.random_pose()[:2])
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    steps = round(fleet.time_s / 0.1)
    return {
        "sim_s_per_wall_s": round(fleet.time_s / wall, 2),
        "sim_s_per_cpu_s": round(fleet.time_s / cpu, 2),
        "wall_ms_per_robot_step": round(1000.0 * wall / (steps * robots), 2),
        "cpu_ms_per_robot_step": round(1000.0 * cpu / (steps * robots), 2),
        "path_m": round(sum(c.path_length_m for c in cores.values()), 1),
    }


def run(args: argparse.Namespace) -> dict[str, Any]:
    from sage.scenes.generator import generate_scene

    scene = generate_scene(args.scene_seed)
    load = os.getloadavg()[0]
    result: dict[str, Any] = {
        "scene_seed": args.scene_seed,
        "camera_and_lidar": _camera_and_lidar(scene, args.others, args.frames),
        "loop": {f"{n}_robots": _loop(scene, n, args.sim_seconds) for n in range(1, args.robots + 1)},
    }
    result["load_average"] = [round(load, 2), round(os.getloadavg()[0], 2)]
    return result

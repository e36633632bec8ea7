"""The built-in simulator: rendering rate, scene generation time, and sim-time speed of a 10 Hz loop.

* **render**: RGB + depth + instance ids per frame at 320x240 and 640x480, from random navigable poses
  of a generated home (median over frames; frames per second = 1 / median), for each camera backend
  (``--renderers``, default both: the Open3D ray caster and the raster renderer), in turn by blocks
  of ten frames so that both see the same load.
* **generate**: ``generate_scene`` for several seeds (median and worst).
* **lidar + map**: one 360-beam scan into the log-odds mapper.
* **loop**: the synchronous runner's shape: ``step(0.1)`` with a frame rendered every step (camera
  10 Hz), the lidar mapped at 2 Hz inside ``step``, and the base driving to random goals; the result
  is simulated seconds per wall-clock second (real-time factor), per backend.

Each measurement per backend sits under the backend's name, with ``raster_speedup`` (raster over
raycast) where both ran. Rendering uses ``--threads`` threads (default 1). For a one-core figure also
pin the process: ``taskset -c 0 sage bench sim``. Wall-clock figures suffer when other jobs share the
cores, so the results also give CPU-time figures (frames per CPU second, sim seconds per CPU second)
and the load average before and after.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from importlib.metadata import version
from typing import TYPE_CHECKING, Any, cast, get_args

import numpy as np

from sage.services.sim.config import CameraConfig, RendererName, SimConfig

RENDERERS: tuple[RendererName, ...] = get_args(RendererName)
TARGET_RENDER_FPS = 300.0
TARGET_LOOP_REAL_TIME = 25.0

if TYPE_CHECKING:
    from sage.services.sim.core import SimCore


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--threads", type=int, default=1, help="rendering threads (0: all cores)")
    parser.add_argument(
        "--renderers",
        type=_renderers,
        default=RENDERERS,
        help=f"camera backends to measure, comma-separated (default: {','.join(RENDERERS)})",
    )
    parser.add_argument("--frames", type=int, default=60, help="frames per render measurement")
    parser.add_argument("--seeds", type=int, default=8, help="scenes generated for the generation timing")
    parser.add_argument("--sim-seconds", type=float, default=60.0, help="sim time of the 10 Hz loop")
    parser.add_argument("--scene-seed", type=int, default=0, help="scene used for render and loop")


def _renderers(text: str) -> tuple[RendererName, ...]:
    names = tuple(name.strip() for name in text.split(",") if name.strip())
    if not names or not set(names) <= set(RENDERERS):
        raise argparse.ArgumentTypeError(f"renderers are {', '.join(RENDERERS)}; got {text!r}")
    return cast(tuple[RendererName, ...], names)


def _sim(scene_seed: int, config: SimConfig, seed: int) -> SimCore:
    """A simulator on a generated home (imported here: Open3D loads slowly, argument parsing should not)."""
    from sage.scenes.generator import generate_scene
    from sage.services.sim.core import SimCore

    return SimCore(generate_scene(scene_seed), config, seed=seed)


def _median_ms(samples: list[float]) -> float:
    return round(1000.0 * statistics.median(samples), 3)


_BLOCK_FRAMES = 10
"""Frames each backend renders in turn: blocks, not single frames, so that drifting load falls on both
alike while neither times its frames in caches the other's frame just flushed (a 16 ms ray cast
evicts what a 3 ms raster frame reuses; one backend is what a simulator runs)."""


def _render(
    scene_seed: int, width: int, height: int, frames: int, threads: int, renderers: tuple[RendererName, ...]
) -> dict[str, Any]:
    camera = CameraConfig(width_px=width, height_px=height)
    sims = {
        name: _sim(scene_seed, SimConfig(camera=camera, raycast_threads=threads, renderer=name), seed=1)
        for name in renderers
    }
    wall: dict[str, list[float]] = {name: [] for name in renderers}
    cpu: dict[str, list[float]] = {name: [] for name in renderers}
    for first in range(0, frames, _BLOCK_FRAMES):
        for name, sim in sims.items():  # same seed, same poses: every backend renders the same views
            for _ in range(min(_BLOCK_FRAMES, frames - first)):
                sim.reset()
                start, start_cpu = time.perf_counter(), time.process_time()
                sim.render_rgbd()
                wall[name].append(time.perf_counter() - start)
                cpu[name].append(time.process_time() - start_cpu)
    results: dict[str, Any] = {}
    for name in renderers:
        ms, cpu_ms = _median_ms(wall[name]), _median_ms(cpu[name])
        results[name] = {
            "median_ms": ms,
            "fps": round(1000.0 / ms, 1),
            "median_cpu_ms": cpu_ms,
            "fps_per_cpu_second": round(1000.0 / max(cpu_ms, 1e-3), 1),
        }
    return _with_speedup(results, "fps")


def _with_speedup(results: dict[str, Any], key: str) -> dict[str, Any]:
    if "raycast" in results and "raster" in results:
        results["raster_speedup"] = round(results["raster"][key] / results["raycast"][key], 2)
    return results


def _generation(seeds: int) -> dict[str, float]:
    from sage.scenes.generator import generate_scene

    times = []
    for seed in range(seeds):
        start = time.perf_counter()
        generate_scene(seed)
        times.append(time.perf_counter() - start)
    return {"median_s": round(statistics.median(times), 4), "max_s": round(max(times), 4), "scenes": seeds}


def _loop(scene_seed: int, sim_seconds: float, threads: int, renderer: RendererName) -> dict[str, Any]:
    sim = _sim(scene_seed, SimConfig(raycast_threads=threads, renderer=renderer), seed=2)
    gt = sim.ground_truth
    cells = np.flatnonzero(gt.navigable)
    rng = np.random.default_rng(3)
    dt = 0.1
    render_s = step_s = 0.0
    scans_before = sim.mapper.scans
    goals = finished = 0
    action = None
    start, start_cpu = time.perf_counter(), time.process_time()
    while sim.time_s < sim_seconds:
        if action is None or sim.action_status(action).done:
            finished += action is not None
            iy, ix = divmod(int(cells[rng.integers(cells.size)]), gt.grid.cols)
            action = sim.goto(*gt.grid.cell_center(iy, ix), timeout_s=60.0)
            goals += 1
        t0 = time.perf_counter()
        sim.step(dt)
        t1 = time.perf_counter()
        sim.render_rgbd()
        render_s += time.perf_counter() - t1
        step_s += t1 - t0
    wall, cpu = time.perf_counter() - start, time.process_time() - start_cpu
    return {
        "sim_s": round(sim.time_s, 2),
        "wall_s": round(wall, 3),
        "cpu_s": round(cpu, 3),
        "real_time_factor": round(sim.time_s / wall, 2),
        "sim_s_per_cpu_s": round(sim.time_s / cpu, 2),
        "render_share": round(render_s / wall, 3),
        "step_share": round(step_s / wall, 3),
        "scans": sim.mapper.scans - scans_before,
        "goals": goals,
        "goals_finished": finished,
        "path_length_m": round(sim.path_length_m, 2),
    }


def _lidar_map(scene_seed: int, frames: int, threads: int) -> dict[str, float]:
    sim = _sim(scene_seed, SimConfig(raycast_threads=threads), seed=4)
    times = []
    for _ in range(frames):
        start = time.perf_counter()
        sim.update_map()
        times.append(time.perf_counter() - start)
    return {"median_ms": _median_ms(times)}


def run(args: argparse.Namespace) -> dict[str, Any]:
    import open3d as o3d

    threads, renderers = int(args.threads), tuple(args.renderers)
    results: dict[str, Any] = {
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
            "cpus_usable": len(os.sched_getaffinity(0)),
            "render_threads": threads,
            "open3d": o3d.__version__,
            "load_average_1m": round(os.getloadavg()[0], 2),
        },
        "render_320x240": _render(args.scene_seed, 320, 240, args.frames, threads, renderers),
        "render_640x480": _render(args.scene_seed, 640, 480, max(10, args.frames // 2), threads, renderers),
        "generate": _generation(args.seeds),
        "lidar_map": _lidar_map(args.scene_seed, args.frames, threads),
        "loop_10hz": _with_speedup(
            {name: _loop(args.scene_seed, args.sim_seconds, threads, name) for name in renderers},
            "real_time_factor",
        ),
    }
    if "raster" in renderers:
        results["machine"]["moderngl"] = version("moderngl")
    targets: dict[str, bool] = {}
    for name in renderers:
        fps, real_time = (
            results["render_320x240"][name]["fps"],
            results["loop_10hz"][name]["real_time_factor"],
        )
        targets[f"{name}:render_320x240_fps>={TARGET_RENDER_FPS:g}"] = fps >= TARGET_RENDER_FPS
        targets[f"{name}:loop_real_time_factor>={TARGET_LOOP_REAL_TIME:g}"] = (
            real_time >= TARGET_LOOP_REAL_TIME
        )
    results["targets_met"] = targets
    results["targets_met"]["generate_max_s<2"] = results["generate"]["max_s"] < 2.0
    results["machine"]["load_average_1m_after"] = round(os.getloadavg()[0], 2)
    return results

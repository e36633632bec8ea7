"""One coordinator cycle on a 50 m x 50 m map at 5 cm (1000 x 1000 cells): p50 and p99 on one core.

A cycle is what the coordinator does per 10 Hz step in the synchronous runner: a base pose, a similarity
sample for two prompts (value map update, algorithm 4), detections every third cycle, a memory answer
every twentieth, and ``tick`` (exploration-map casting, relevance maps, frontiers, scoring, fusion and
the behavior tree). The scene is a fully mapped building of 5 m rooms with doors, so the explored area,
and with it the frontier extraction window, keeps growing along a serpentine drive through the rooms;
the navigation commands the tree issues are not executed (the drive is scripted).

Wall time and the thread's CPU time are both reported: on a shared machine the wall time also counts
the time spent waiting for the core (the load average is reported too), the CPU time does not.
Per-stage medians are measured afterwards by calling each stage alone on the final state; the frontier
stage is given both as it runs per tick (the box of one new view) and as a rebuild of the whole explored
box, for comparison; the visibility stage both as the one shared cast per pose and as the three separate
casts (value, exploration, relevance ranges) it replaced.

``cycle_with_occupancy`` is a second, shorter drive on a map that is revealed as the robot goes (every
cell within the lidar's range of the path so far is known, the rest unknown) and published every cycle,
so each cycle also pays the occupancy update (validation, obstacle distances, the changed-cell box,
frontier bookkeeping): the figure to set beside per-step costs of methods that rebuild their maps from
every frame, as VLFM does.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from sage.services.coordinator.config import CoordinatorConfig
from sage.services.coordinator.core import CoordinatorCore
from sage.services.coordinator.nodes import memory_node
from sage.services.coordinator.observations import DetectionObservation, SimilarityObservation
from sage.services.coordinator.visibility import VisibilityCaster

_RESOLUTION_M = 0.05
_ROOM_M = 5.0
_LIDAR_RANGE_M = 6.0
_TARGET_P50_MS = 4.0
"""Issue 14's target for one cycle on this map (it was 20 ms before the shared visibility cast)."""


def building(size_m: float, seed: int) -> np.ndarray:
    """A fully mapped grid of rooms with 1 m doors on the room centre lines and some furniture."""
    n = round(size_m / _RESOLUTION_M)
    grid = np.zeros((n, n), dtype=np.int8)
    room = round(_ROOM_M / _RESOLUTION_M)
    door = round(0.5 / _RESOLUTION_M)
    for k in range(0, n + 1, room):
        grid[max(0, k - 1) : k + 1, :] = 100
        grid[:, max(0, k - 1) : k + 1] = 100
    for k in range(room, n, room):
        for c in range(room // 2, n, room):
            grid[k - 1 : k + 1, c - door : c + door] = 0
            grid[c - door : c + door, k - 1 : k + 1] = 0
    rng = np.random.default_rng(seed)
    for _ in range(int((n / room) ** 2 * 2)):
        r, c = rng.integers(0, n - 20, size=2)
        h, w = rng.integers(8, 20, size=2)
        if abs((r % room) - room // 2) > 25 and abs((c % room) - room // 2) > 25:
            grid[r : r + h, c : c + w] = 100
    return grid


def serpentine(size_m: float, n_steps: int, speed_m_s: float, dt_s: float) -> np.ndarray:
    """(x, y, yaw) along the room centre lines, row by row, looking around +-0.5 rad while driving."""
    rows = np.arange(_ROOM_M / 2, size_m, _ROOM_M)
    waypoints = []
    for i, y in enumerate(rows):
        xs = (_ROOM_M / 2, size_m - _ROOM_M / 2)
        waypoints += [(xs[i % 2], y), (xs[1 - i % 2], y)]
    path = np.array(waypoints)
    seg = np.diff(path, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    s = np.minimum(np.arange(n_steps) * speed_m_s * dt_s, seg_len.sum() - 1e-6)
    k = np.searchsorted(np.cumsum(seg_len), s, side="right")
    start = np.concatenate([[0.0], np.cumsum(seg_len)])[k]
    t = (s - start) / seg_len[k]
    xy = path[k] + t[:, None] * seg[k]
    heading = np.arctan2(seg[k, 1], seg[k, 0])
    yaw = heading + 0.5 * np.sin(np.arange(n_steps) * dt_s * 0.8)
    return np.column_stack([xy, yaw])


def _percentiles(samples_s: list[float]) -> dict[str, float]:
    a = np.array(samples_s) * 1e3
    return {
        "p50_ms": float(np.percentile(a, 50)),
        "p99_ms": float(np.percentile(a, 99)),
        "mean_ms": float(a.mean()),
        "max_ms": float(a.max()),
        "n": int(a.size),
    }


def _median_ms(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e3)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``sage bench coordinator``."""
    parser.add_argument("--size-m", type=float, default=50.0, help="side of the square map (m)")
    parser.add_argument("--steps", type=int, default=1500, help="cycles to time (10 Hz sim time)")
    parser.add_argument("--warmup", type=int, default=20, help="cycles not timed (first grid, tables)")
    parser.add_argument("--seed", type=int, default=0, help="furniture seed")
    parser.add_argument(
        "--occupancy-steps", type=int, default=300, help="cycles of the drive that also updates the map"
    )


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Run the benchmark pinned to one CPU (when the OS allows) and return its figures."""
    pinned = None
    if hasattr(os, "sched_getaffinity"):
        previous = os.sched_getaffinity(0)
        pinned = min(previous)
        os.sched_setaffinity(0, {pinned})
    try:
        return _run(args, pinned)
    finally:
        if pinned is not None:
            os.sched_setaffinity(0, previous)


def _drive(
    core: CoordinatorCore,
    poses: np.ndarray,
    rng: np.random.Generator,
    size_m: float,
    warmup: int,
    reveal: np.ndarray | None = None,
) -> tuple[list[float], list[float], list[float]]:
    """Run the cycles along ``poses``; returns the timed (cycle wall, cycle CPU, tick wall) seconds.

    With ``reveal`` (the full grid), each cycle first publishes the map known so far: ``reveal`` where
    a cell lies within ``_LIDAR_RANGE_M`` of a pose driven through, unknown elsewhere.
    """
    dt = 0.1
    cycle: list[float] = []
    cycle_cpu: list[float] = []
    ticks: list[float] = []
    known = None if reveal is None else np.zeros_like(reveal, dtype=bool)
    if reveal is not None:
        n = round(_LIDAR_RANGE_M / _RESOLUTION_M)
        dr, dc = np.mgrid[-n : n + 1, -n : n + 1]
        disk = np.hypot(dr, dc) <= n
    for i, (x, y, yaw) in enumerate(poses):
        now = round((i + 1) * dt, 6)
        published = None
        if reveal is not None and known is not None:
            r, c = round(y / _RESOLUTION_M), round(x / _RESOLUTION_M)
            r0, c0 = max(0, r - n), max(0, c - n)
            r1, c1 = min(known.shape[0], r + n + 1), min(known.shape[1], c + n + 1)
            known[r0:r1, c0:c1] |= disk[r0 - r + n : r1 - r + n, c0 - c + n : c1 - c + n]
            published = np.where(known, reveal, np.int8(-1)).astype(np.int8)
        c0_cpu = time.thread_time()
        t0 = time.perf_counter()
        if published is not None:
            core.on_occupancy(published, _RESOLUTION_M, (0.0, 0.0))
        core.on_pose(x, y, yaw, now)
        core.on_similarity(SimilarityObservation.facing(rng.uniform(0.2, 0.45, size=2), x, y, yaw, now))
        if i % 3 == 0:
            dets = [
                DetectionObservation(k, (x + 2.0 * math.cos(yaw + d), y + 2.0 * math.sin(yaw + d), 0.5), 0.4)
                for k, d in enumerate((-0.2, 0.3))
            ]
            core.on_detections(dets, now)
        if i % 20 == 0:
            mem = [
                memory_node(k, (rng.uniform(0, size_m), rng.uniform(0, size_m), 0.5), rng.uniform(0, 1))
                for k in range(10)
            ]
            core.on_memory_nodes(mem, now)
        t1 = time.perf_counter()
        core.tick(now)
        t2 = time.perf_counter()
        c2_cpu = time.thread_time()
        if i >= warmup:
            cycle.append(t2 - t0)
            cycle_cpu.append(c2_cpu - c0_cpu)
            ticks.append(t2 - t1)
    return cycle, cycle_cpu, ticks


def _new_task(grid: np.ndarray) -> CoordinatorCore:
    core = CoordinatorCore(CoordinatorConfig())
    core.on_occupancy(grid, _RESOLUTION_M, (0.0, 0.0))
    core.start_task("bench", "bed", "a door leading to a bedroom", time_limit_s=1e6, now_s=0.0)
    return core


def _run(args: argparse.Namespace, pinned_cpu: int | None) -> dict[str, Any]:
    grid = building(args.size_m, args.seed)
    poses = serpentine(args.size_m, args.warmup + args.steps, 0.5, 0.1)
    core = _new_task(grid)
    cycle, cycle_cpu, ticks = _drive(core, poses, np.random.default_rng(args.seed), args.size_m, args.warmup)

    world = core.world
    assert world.occupancy is not None and world.geometry is not None and world.pose is not None
    x, y, yaw = world.pose
    now = round(len(poses) * 0.1, 6)
    occupancy, geometry, cfg = world.occupancy, world.geometry, world.config
    shared = world.visibility()
    hfov = world.exploration.hfov_rad
    relevance_hfov = math.radians(cfg.relevance.exploration.sector_fov_deg)
    ranges = (cfg.value_map.max_range_m, cfg.exploration_map.max_range_m, cfg.relevance.memory.max_range_m)
    separate = [VisibilityCaster(_RESOLUTION_M, r) for r in ranges]
    cast_box = shared.cast(occupancy, geometry, x, y, yaw, hfov, ranges[1]).bounding_box()
    seen_box = world.exploration.seen_box
    assert cast_box is not None and seen_box is not None

    def separate_casts() -> None:
        for caster, r, h in zip(separate, ranges, (hfov, hfov, relevance_hfov), strict=True):
            caster.cast(occupancy, geometry, x, y, yaw, h, r)

    stages = {
        "value_map_update_ms": _median_ms(
            lambda: world.value_map.update(occupancy, shared.caster, np.array([0.3, 0.3]), x, y, yaw, True),
            50,
        ),
        "shared_cast_one_pose_ms": _median_ms(
            lambda: shared.caster.cast(occupancy, geometry, x, y, yaw, shared.hfov_rad, shared.max_range_m),
            50,
        ),
        "separate_casts_one_pose_ms": _median_ms(separate_casts, 50),
        "frontiers_refresh_one_view_ms": _median_ms(lambda: world.refresh_frontiers(cast_box), 20),
        "frontiers_refresh_whole_explored_box_ms": _median_ms(lambda: world.refresh_frontiers(seen_box), 10),
        "scoring_and_fusion_ms": _median_ms(lambda: world.score_nodes(now), 20),
    }
    window_cells = (seen_box[1] - seen_box[0] + 1) * (seen_box[3] - seen_box[2] + 1)
    casts = {
        "casts": shared.casts,
        "reuses": shared.reuses,
        "detection_tracks_at_end": len(world.detections.tracks),
    }

    unknown = np.full(grid.shape, -1, dtype=np.int8)
    mapping_core = _new_task(unknown)
    with_map, with_map_cpu, _ = _drive(
        mapping_core,
        poses[: args.warmup + args.occupancy_steps],
        np.random.default_rng(args.seed),
        args.size_m,
        args.warmup,
        reveal=grid,
    )
    return {
        "benchmark": "coordinator",
        "map_cells": int(grid.size),
        "map_size_m": args.size_m,
        "resolution_m": _RESOLUTION_M,
        "cycle": _percentiles(cycle),
        "cycle_cpu_time": _percentiles(cycle_cpu),
        "tick_only": _percentiles(ticks),
        "cycle_with_occupancy": _percentiles(with_map),
        "cycle_with_occupancy_cpu_time": _percentiles(with_map_cpu),
        "stages_median": stages,
        "visibility": casts,
        "explored_box_cells_at_end": window_cells,
        "recorded_poses": len(world.exploration.poses),
        "frontiers_at_end": len(world.frontier_nodes),
        "target_p50_ms": _TARGET_P50_MS,
        "meets_target": bool(np.percentile(np.array(cycle) * 1e3, 50) <= _TARGET_P50_MS),
        "meets_target_cpu_time": bool(np.percentile(np.array(cycle_cpu) * 1e3, 50) <= _TARGET_P50_MS),
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "pinned_cpu": pinned_cpu,
            "cpus_visible": os.cpu_count(),
        },
    }

"""One episode in one process: build the arm's stack, run its queries in order, judge each one.

This is what a worker process executes. Its input is an :class:`EpisodeTask` as JSON text and its
output is one JSON-able record per query, handed to ``emit`` as soon as the query is judged, so the
parent can write it to disk before the next query starts (an interrupted run loses at most the query
in progress).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sage.common.scene import Scene
from sage.fleet_runner import FleetQueryRun, FleetRunner, build_fleet_cores
from sage.runner import SyncRunner
from sage.scenes.generator import generate_scene
from sage.services.memory.results import MemoryStats
from sage.services.sim.config import FleetConfig as SimFleetConfig
from sage.services.sim.core import SimCore
from sage.services.sim.home_changes import HomeChangeConfig, apply_home_changes
from sage.stack import StackConfig, build_cores

from .config import ArmConfig
from .episodes import EpisodeSpec
from .judge import QueryJudgement, judge, judge_run
from .oracle import PolicyRun, run_oracle_query
from .probes import DetectionProbe, StageClock, commit_rule, install_probes, track_json
from .stale import stale_fields
from .targets import TargetMapping

TIMING_FIELDS = ("wall_s", "cpu_s", "stages")
"""Record fields measured on the wall or CPU clock: they differ between runs; everything else repeats."""

TRAJECTORY_SPACING_M = 0.1
"""Trajectories are stored as points at least this far apart (plus the last pose)."""

Emit = Callable[[dict[str, Any]], None]


@dataclass(frozen=True)
class EpisodeTask:
    """Everything a worker needs for one episode; travels between processes as JSON text."""

    spec: EpisodeSpec
    arm: ArmConfig
    stack: StackConfig
    step_s: float
    time_limit_s: float
    skip: frozenset[int]
    """Query indexes already recorded: they run again (memory carries over) but are not emitted."""
    targets: dict[str, TargetMapping] = field(default_factory=dict)
    """The categories each open-vocabulary query names; a query not here is a category name."""
    home_changes: HomeChangeConfig = field(default_factory=HomeChangeConfig)
    """Objects moved, removed or added before each query after the first (a changing home)."""
    fleet: SimFleetConfig = field(default_factory=SimFleetConfig)
    """The arm's robots and their start settings (``EvalConfig.fleet_of``); one robot: the single runner."""

    def target(self, query: str) -> str | TargetMapping:
        return self.targets.get(query, query)

    def categories(self, queries: tuple[str, ...] | list[str]) -> set[str]:
        """The categories ``queries`` name."""
        found: set[str] = set()
        for query in queries:
            target = self.target(query)
            found |= {target} if isinstance(target, str) else set(target.categories)
        return found

    def change_home(self, sim: SimCore, index: int, rng: np.random.Generator) -> dict[str, Any]:
        """Before query ``index``: the configured changes (none before the first), as the record field
        ``home_changes`` (no field at all in a static home, so its records are what they were).

        Moves prefer the categories of this and later queries; no query's last target is removed."""
        if not self.home_changes.enabled:
            return {}
        if index == 0:
            return {"home_changes": []}
        queries = self.spec.queries
        focus, keep = self.categories(queries[index:]), self.categories(queries)
        changes = apply_home_changes(sim, self.home_changes, rng, focus, keep)
        return {"home_changes": [c.to_json() for c in changes]}

    def stale(
        self,
        changes: dict[str, Any],
        history: list[dict[str, Any]],
        query: str,
        sim: SimCore,
        trajectory: list[tuple[float, float, float]],
    ) -> dict[str, Any]:
        """The query's changing-home fields: its ``home_changes`` and, against the episode's ``history``
        of changes (extended here), how stale the memory of its target was (:mod:`.stale`)."""
        if not changes:
            return {}
        history.extend(changes["home_changes"])
        return changes | stale_fields(history, self.categories([query]), sim, trajectory, self.step_s)

    def change_rng(self) -> np.random.Generator:
        """The episode's stream of home changes: the same for every arm of a (scene, start) pair."""
        return np.random.default_rng([self.home_changes.seed, self.spec.scene_seed, self.spec.start_index])

    def to_json(self) -> str:
        return json.dumps(
            {
                "spec": {
                    "arm": self.spec.arm,
                    "scene_seed": self.spec.scene_seed,
                    "start_index": self.spec.start_index,
                    "queries": list(self.spec.queries),
                },
                "arm": self.arm.model_dump(mode="json"),
                "stack": self.stack.model_dump(mode="json"),
                "step_s": self.step_s,
                "time_limit_s": self.time_limit_s,
                "skip": sorted(self.skip),
                "targets": [m.to_json() for m in self.targets.values()],
                "home_changes": self.home_changes.model_dump(mode="json"),
                "fleet": self.fleet.model_dump(mode="json"),
            }
        )

    @classmethod
    def from_json(cls, text: str) -> EpisodeTask:
        data = json.loads(text)
        spec = data["spec"]
        return cls(
            spec=EpisodeSpec(
                spec["arm"], int(spec["scene_seed"]), int(spec["start_index"]), tuple(spec["queries"])
            ),
            arm=ArmConfig.model_validate(data["arm"]),
            stack=StackConfig.model_validate(data["stack"]),
            step_s=float(data["step_s"]),
            time_limit_s=float(data["time_limit_s"]),
            skip=frozenset(int(q) for q in data["skip"]),
            targets={
                m["phrase"]: TargetMapping(m["phrase"], tuple(m["categories"]), m["method"], m["detail"])
                for m in data.get("targets", [])
            },
            home_changes=HomeChangeConfig.model_validate(data.get("home_changes", {})),
            fleet=SimFleetConfig.model_validate(data.get("fleet", {})),
        )


def run_episode(task: EpisodeTask, emit: Emit) -> None:
    """Run every query of the episode in order and emit a record for each one not in ``task.skip``."""
    scene = generate_scene(task.spec.scene_seed)
    if task.arm.policy == "oracle":
        _run_oracle(task, SimCore(scene, task.stack.sim, task.spec.start_index), emit)
    elif len(task.fleet.robots) > 1:
        _run_fleet(task, scene, emit)
    else:
        _run_sage(task, scene, emit)


def _run_oracle(task: EpisodeTask, sim: SimCore, emit: Emit) -> None:
    changes_rng, history = task.change_rng(), list[dict[str, Any]]()
    for index, category in enumerate(task.spec.queries):
        changes = task.change_home(sim, index, changes_rng)
        wall, cpu = time.perf_counter(), time.process_time()
        run = run_oracle_query(sim, task.target(category), task.time_limit_s, task.step_s)
        changes = task.stale(changes, history, category, sim, run.trajectory)
        verdict = judge_policy_run(sim, task.target(category), run)
        if index not in task.skip:
            extra = {
                "wall_s": time.perf_counter() - wall,
                "cpu_s": time.process_time() - cpu,
                "stages": {},
                **changes,
            }
            emit(_record(task, index, verdict, run.start_pose, run.final_pose, run.trajectory, extra))


def _run_sage(task: EpisodeTask, scene: Scene, emit: Emit) -> None:
    cores = build_cores(task.stack, scene, seed=task.spec.start_index)
    if task.arm.memory == "off":
        cores.coordinator.set_source_alive("memory", False)
    clock, detections = StageClock(), DetectionProbe(cores.coordinator)
    install_probes(cores, clock, detections)
    categories = {o.id: o.category for o in scene.objects}
    runner = SyncRunner(cores, task.step_s)
    changes_rng, history = task.change_rng(), list[dict[str, Any]]()
    for index, category in enumerate(task.spec.queries):
        changes = task.change_home(cores.sim, index, changes_rng)
        clock.reset()
        detections.start(cores.sim.time_s)
        wall, cpu = time.perf_counter(), time.process_time()
        run = runner.run_query(category, time_limit_s=task.time_limit_s)
        changes = task.stale(changes, history, category, cores.sim, run.trajectory)
        verdict = judge_run(run, task.target(category), cores.sim)
        if index in task.skip:
            continue
        extra = {
            "wall_s": time.perf_counter() - wall,
            "cpu_s": time.process_time() - cpu,
            "stages": clock.summary(),
            "tracks": [track_json(t, categories, verdict.categories) for t in detections.tracks()],
            "commit_rule": commit_rule(cores.coordinator.config.detection),
            "detector_frames": run.detector_frames,
            "keyframes": run.keyframes,
            "memory": _memory_json(cores.memory.stats()),
            **changes,
        }
        emit(_record(task, index, verdict, run.start_pose, run.final_pose, run.trajectory, extra))


def _run_fleet(task: EpisodeTask, scene: Scene, emit: Emit) -> None:
    """Every query searched by the whole fleet at once (:class:`~sage.fleet_runner.FleetRunner`).

    The query is judged on the robot that confirmed a target first (a wrong object ends it for all, as
    it would on real robots), or on robot0 when none did; its record's pose, path, SPL and trajectory
    are that robot's. The field ``fleet`` adds what the fleet did: who found it and when, and each
    robot's outcome, path and trajectory (:func:`fleet_json`).
    """
    cores = build_fleet_cores(task.stack, scene, task.spec.start_index, task.fleet)
    if task.arm.memory == "off":
        for coordinator in cores.coordinators.values():
            coordinator.set_source_alive("memory", False)
    runner = FleetRunner(cores, task.step_s)
    for index, query in enumerate(task.spec.queries):
        wall, cpu = time.perf_counter(), time.process_time()
        run = runner.run_query(query, time_limit_s=task.time_limit_s)
        judged = run.finder or cores.robot_ids[0]
        mine = run.runs[judged]
        verdict = judge_run(mine, task.target(query), cores.sim.robots[judged])
        if index in task.skip:
            continue
        extra = {
            "wall_s": time.perf_counter() - wall,
            "cpu_s": time.process_time() - cpu,
            "stages": {},
            "detector_frames": sum(r.detector_frames for r in run.runs.values()),
            "keyframes": sum(r.keyframes for r in run.runs.values()),
            "memory": _memory_json(cores.memory.stats()),
            "fleet": fleet_json(run, judged),
        }
        emit(_record(task, index, verdict, mine.start_pose, mine.final_pose, mine.trajectory, extra))


def fleet_json(run: FleetQueryRun, judged: str) -> dict[str, Any]:
    """A fleet query's record field: the judged robot, the finder and its time to find (None when no
    robot confirmed a target), the fleet's time and total path, and per robot its outcome, reason, path
    and thinned trajectory."""
    return {
        "judged_robot": judged,
        "finder": run.finder,
        "time_to_find_s": run.time_to_find_s,
        "sim_time_s": run.sim_time_s,
        "total_path_length_m": run.total_path_length_m,
        "robots": {
            robot: {
                "outcome": r.status.outcome,
                "reason": r.status.reason,
                "path_length_m": r.path_length_m,
                "start_pose": [round(v, 4) for v in r.start_pose],
                "final_pose": [round(v, 4) for v in r.final_pose],
                "trajectory": thin_trajectory(r.trajectory, TRAJECTORY_SPACING_M),
            }
            for robot, r in run.runs.items()
        },
    }


def _memory_json(stats: MemoryStats) -> dict[str, int]:
    return {
        "blocks_used": stats.blocks_used,
        "bytes_held": stats.bytes_held,
        "regions": stats.regions,
        "keyframes_integrated": stats.keyframes_integrated,
    }


def judge_policy_run(sim: SimCore, target: str | TargetMapping, run: PolicyRun) -> QueryJudgement:
    """:func:`~sage.evaluation.judge.judge` for a query driven by a policy other than the runner."""
    return judge(
        sim,
        target,
        run.prompt,
        run.outcome,
        run.reason,
        run.start_pose,
        run.final_pose,
        run.path_length_m,
        run.sim_time_s,
        run.max_visible_px,
    )


def _record(
    task: EpisodeTask,
    index: int,
    verdict: QueryJudgement,
    start_pose: tuple[float, float, float],
    final_pose: tuple[float, float, float],
    trajectory: list[tuple[float, float, float]],
    extra: dict[str, Any],
) -> dict[str, Any]:
    spec = task.spec
    return {
        "arm": spec.arm,
        "scene_seed": spec.scene_seed,
        "start_index": spec.start_index,
        "query_index": index,
        "episode": spec.episode_id,
        **verdict.to_json(),
        "start_pose": [round(v, 4) for v in start_pose],
        "final_pose": [round(v, 4) for v in final_pose],
        "trajectory": thin_trajectory(trajectory, TRAJECTORY_SPACING_M),
        **extra,
    }


def thin_trajectory(poses: list[tuple[float, float, float]], spacing_m: float) -> list[list[float]]:
    """``[x, y]`` points at least ``spacing_m`` apart, first and last pose always kept."""
    if not poses:
        return []
    out = [[round(poses[0][0], 3), round(poses[0][1], 3)]]
    for x, y, _ in poses[1:]:
        if math.hypot(x - out[-1][0], y - out[-1][1]) >= spacing_m:
            out.append([round(x, 3), round(y, 3)])
    last = [round(poses[-1][0], 3), round(poses[-1][1], 3)]
    if out[-1] != last:
        out.append(last)
    return out

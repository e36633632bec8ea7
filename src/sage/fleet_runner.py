"""The synchronous fleet runner: N robots in one simulated home, one shared memory, one clock (issue 22).

What :class:`~sage.runner.SyncRunner` is to one robot, :class:`FleetRunner` is to a fleet: every core
in one process, stepped deterministically on sim time (DESIGN.md rule 2(b)). The robots live in one
:class:`~sage.services.sim.fleet.SimFleet`; each has its own scorer, detector and coordinator, and all
share ONE memory core in fleet mode (each robot's keyframes integrated with its robot id, each robot's
queries answered in its map frame: :class:`~sage.runner.MemoryLink`).

One query is every robot searching the same prompt at the same time, each from where it stands. Per
step of ``step_s``:

1. every robot's stages, in robot order, as the single-robot runner does them
   (:meth:`~sage.runner.RobotStages.step`; within a step a robot's keyframe is in the memory before
   the next robot's query, so robot order is the only tie-break);
2. the fleet messages between the coordinators, as the Zenoh adapter
   (:mod:`sage.services.coordinator.fleet_link`) delivers them: what each coordinator says to send
   after its tick (a new, renewed or released claim, a confirmed target) goes to every coordinator,
   its own included, heard on the receiver's clock (``ClaimTable.hear``: its time-to-live runs from
   now), and a found announcement ends the others' searches for the same prompt as
   ``found_by_other``; such a robot carries out its cancel at once (the adapter does at its next tick)
   and its release goes out in the same step. Messages sent in a step reach everyone after every
   robot's stages of that step: no robot hears a claim earlier than another because of its index;
3. one ``SimFleet.step``.

A robot whose task has ended stops there (its coordinator is idle, it stands where it stopped, and its
:class:`~sage.runner.QueryRun` is taken at that step); the query ends when every robot's task has ended.
With ``coordinator.fleet.enabled`` false the robots share the memory but search independently (no
claims, no found announcements): the uncoordinated arm. A fleet of one robot is
:class:`~sage.runner.SyncRunner`, result for result, on the same seeds.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import TypeAlias

from sage.common.scene import MeshData, Scene
from sage.runner import (
    DEADLINE_MARGIN_S,
    STEP_S,
    MemoryLink,
    QueryRun,
    RenderPolicy,
    RobotStages,
    check_runner_settings,
    stage_rates,
)
from sage.services.coordinator.core import CoordinatorCore, TaskStatus
from sage.services.coordinator.fleet import FoundAnnouncement, OutgoingClaim
from sage.services.detector.core import DetectorCore
from sage.services.memory.core import MemoryCore
from sage.services.memory.fleet import FleetConfig as MemoryFleetConfig
from sage.services.memory.fleet import FleetFrames
from sage.services.scorer.core import ScorerCore
from sage.services.sim.config import FleetConfig as SimFleetConfig
from sage.services.sim.fleet import SimFleet
from sage.stack import StackConfig, build_detector, build_memory, build_scorer

FleetMessage: TypeAlias = OutgoingClaim | FoundAnnouncement

SOLO_ROBOT_ID = "robot0"
"""The robot of a fleet that lists none (the services' default ``robot_id``)."""


@dataclass
class FleetCores:
    """A fleet's cores in one process: the simulated home, each robot's scorer, detector and
    coordinator, and the one memory they share (with the fleet's frames)."""

    config: StackConfig
    sim: SimFleet
    scorers: dict[str, ScorerCore]
    detectors: dict[str, DetectorCore]
    coordinators: dict[str, CoordinatorCore]
    memory: MemoryCore
    frames: FleetFrames

    @property
    def robot_ids(self) -> tuple[str, ...]:
        return tuple(self.sim.robots)


def build_fleet_cores(
    config: StackConfig,
    scene: Scene,
    seed: int,
    fleet: SimFleetConfig | None = None,
    meshes: dict[str, MeshData] | None = None,
) -> FleetCores:
    """Every core of the robots ``fleet.robots`` (none listed: one, ``robot0``) from one config; the
    first robot starts where ``build_cores`` starts, the others as ``fleet`` says.

    Every robot's SLAM map is the simulated home's frame, so the memory's and the coordinators' maps
    from each robot into the common frame are the identity (their configs' default).
    """
    fleet = fleet if fleet is not None else SimFleetConfig()
    sim = SimFleet(scene, config.sim, seed, fleet.robots or [SOLO_ROBOT_ID], fleet, meshes or None)
    ids = list(sim.robots)
    return FleetCores(
        config=config,
        sim=sim,
        scorers={robot: build_scorer(config) for robot in ids},
        detectors={robot: build_detector(config) for robot in ids},
        coordinators={robot: CoordinatorCore(config.coordinator, robot_id=robot) for robot in ids},
        memory=build_memory(config),
        frames=FleetFrames(config.memory.robot_id, MemoryFleetConfig(robots=ids)),
    )


@dataclass(frozen=True)
class FleetQueryRun:
    """One query of the whole fleet: each robot's run, who found the target and when.

    ``runs`` holds each robot's :class:`~sage.runner.QueryRun`, ended at the step its task ended
    (trajectory, path, final pose and final frame of that moment). ``finder`` is the robot that
    confirmed the target first (robot order breaks a tie within one step), None when none did;
    ``time_to_find_s`` is the sim time from the query's start to that confirmation. Judge success on
    the finder's simulator: ``judge_run(run.finder_run, target, cores.sim.robots[run.finder])``.
    """

    prompt: str
    runs: dict[str, QueryRun]
    finder: str | None
    time_to_find_s: float | None
    sim_time_s: float
    """From the query's start until every robot's task had ended."""

    @property
    def finder_run(self) -> QueryRun | None:
        return None if self.finder is None else self.runs[self.finder]

    @property
    def path_lengths_m(self) -> dict[str, float]:
        return {robot: run.path_length_m for robot, run in self.runs.items()}

    @property
    def total_path_length_m(self) -> float:
        return sum(self.path_lengths_m.values())


class FleetRunner:
    """Drives :class:`FleetCores` on sim time (module docstring); the memory and every robot's place
    persist across :meth:`run_query` calls."""

    def __init__(self, cores: FleetCores, step_s: float = STEP_S, render: RenderPolicy = "consumed") -> None:
        check_runner_settings(step_s, render)
        self.cores = cores
        self.step_s = step_s
        rates = stage_rates(cores.config)
        self.stages = {
            robot: RobotStages(
                cores.sim.robots[robot],
                cores.scorers[robot],
                cores.detectors[robot],
                MemoryLink(cores.memory, robot, cores.frames),
                cores.coordinators[robot],
                rates,
                step_s,
                render,
                robot_id=robot,
                after_tick=partial(self._take_messages, robot),
            )
            for robot in cores.robot_ids
        }
        self._outbox: list[tuple[str, FleetMessage]] = []
        self._queries = 0

    def run_query(
        self,
        prompt: str,
        zero_shot_prompt: str | None = None,
        time_limit_s: float = 300.0,
        on_step: Callable[[float, dict[str, TaskStatus]], None] | None = None,
    ) -> FleetQueryRun:
        """Every robot searches for ``prompt`` until every robot's task has ended.

        ``on_step`` sees each step's time and every robot's status after the step's fleet messages.
        """
        fleet = self.cores.sim
        self._queries += 1
        start_s = fleet.time_s
        for stages in self.stages.values():
            stages.start(f"q{self._queries}", prompt, zero_shot_prompt, time_limit_s)
        active = dict(self.stages)
        runs: dict[str, QueryRun] = {}
        finder: str | None = None
        time_to_find: float | None = None
        deadline_s = start_s + time_limit_s + DEADLINE_MARGIN_S
        while fleet.time_s < deadline_s:
            now = fleet.time_s
            for stages in active.values():
                stages.step(now)
            self._deliver(now)
            if on_step is not None:
                on_step(now, {robot: s.coordinator.status() for robot, s in self.stages.items()})
            for robot, stages in list(active.items()):
                status = stages.coordinator.status()
                if not status.done:
                    continue
                runs[robot] = stages.finish()
                del active[robot]
                if status.outcome == "found" and finder is None:
                    finder, time_to_find = robot, now - start_s
            if not active:
                break
            fleet.step(self.step_s)
        else:
            for stages in active.values():
                stages.stop(fleet.time_s, "runner deadline")
            self._deliver(fleet.time_s)
            runs.update({robot: stages.finish() for robot, stages in active.items()})
        return FleetQueryRun(
            prompt=prompt,
            runs={robot: runs[robot] for robot in self.stages},
            finder=finder,
            time_to_find_s=time_to_find,
            sim_time_s=fleet.time_s - start_s,
        )

    def _take_messages(self, robot: str, now_s: float) -> None:
        """What ``robot``'s coordinator sends after a tick (``FleetLink.after_tick``), into the outbox."""
        coordinator = self.cores.coordinators[robot]
        claim = coordinator.fleet_claim(now_s)
        if claim is not None:
            self._outbox.append((robot, claim))
        found = coordinator.take_found()
        if found is not None:
            self._outbox.append((robot, found))

    def _deliver(self, now_s: float) -> None:
        """Every message in the outbox to every coordinator, as ``FleetLink`` hands them to its core.

        A search a found announcement ends carries out its cancel at once; what that tick sends (the
        release of its claim) is delivered in this same call.
        """
        while self._outbox:
            sender, message = self._outbox.pop(0)
            for robot, coordinator in self.cores.coordinators.items():
                if isinstance(message, OutgoingClaim):
                    coordinator.fleet.table.hear(
                        sender, message.task_id, message.position, message.since_s, message.ttl_s, now_s
                    )
                elif coordinator.on_fleet_found(sender, message.prompt, message.position, now_s):
                    self.stages[robot].tick(now_s)

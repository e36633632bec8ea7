"""The synchronous fleet runner: one robot is the single-robot runner; two share a memory, split the
search through claims and end each other's search when one finds the target."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scene_helpers import box, two_rooms

from sage.evaluation.judge import judge_run
from sage.fleet_runner import FleetQueryRun, FleetRunner, build_fleet_cores
from sage.runner import QueryRun, SyncRunner
from sage.scenes.generator import generate_scene
from sage.services.coordinator.core import TaskStatus
from sage.services.coordinator.nodes import SearchNode
from sage.services.sim.config import FleetConfig
from sage.stack import StackConfig, build_cores

RASTER = {"sim": {"renderer": "raster"}}


def fleet_config(**coordinator_fleet: object) -> StackConfig:
    return StackConfig.model_validate(
        {**RASTER, "coordinator": {"fleet": {"enabled": True, **coordinator_fleet}}}
    )


def two_robots(scene, poses: dict | None = None, **coordinator_fleet: object) -> FleetRunner:
    robots = FleetConfig(robots=["robot0", "robot1"], start_poses=poses or {})
    return FleetRunner(build_fleet_cores(fleet_config(**coordinator_fleet), scene, 0, robots))


def assert_same_run(a: QueryRun, b: QueryRun) -> None:
    assert (a.status, a.record, a.start_pose, a.final_pose) == (
        b.status,
        b.record,
        b.start_pose,
        b.final_pose,
    )
    assert (a.path_length_m, a.sim_time_s, a.trajectory, a.captures) == (
        b.path_length_m,
        b.sim_time_s,
        b.trajectory,
        b.captures,
    )
    assert (a.detector_frames, a.keyframes, a.max_visible_px) == (
        b.detector_frames,
        b.keyframes,
        b.max_visible_px,
    )
    assert (a.camera_ticks, a.frames_rendered) == (b.camera_ticks, b.frames_rendered)
    assert a.final_frame is not None and b.final_frame is not None
    for image in ("rgb", "depth", "instance_ids"):
        assert np.array_equal(getattr(a.final_frame, image), getattr(b.final_frame, image)), image


def test_a_fleet_of_one_is_the_single_robot_runner_query_for_query() -> None:
    """Coordination on: alone, a robot hears only itself, which changes nothing."""
    scene = generate_scene(1)
    solo = SyncRunner(build_cores(StackConfig.model_validate(RASTER), scene, seed=0))
    fleet = FleetRunner(build_fleet_cores(fleet_config(), scene, 0))
    for prompt, limit in (("bed", 8.0), ("sofa", 4.0)):  # the second starts where the first ended
        alone, together = (
            solo.run_query(prompt, time_limit_s=limit),
            fleet.run_query(prompt, time_limit_s=limit),
        )
        assert list(together.runs) == ["robot0"]
        assert_same_run(alone, together.runs["robot0"])
        assert together.sim_time_s == alone.sim_time_s and together.total_path_length_m == alone.path_length_m
        assert together.finder is None and together.time_to_find_s is None  # neither query is found


BED = box(1, 7.0, 2.0, (1.0, 1.6, 0.5), category="bed", color_name="blue", color_rgb=(0.1, 0.2, 0.8))


def test_the_first_robot_to_confirm_ends_the_others_search_as_found_by_other() -> None:
    """robot0 faces the bed across the room; robot1, in the other room, is told and stops there."""
    scene = two_rooms(objects=[BED])
    poses = {"robot0": (5.0, 2.0, 0.0), "robot1": (1.0, 1.0, math.pi)}
    runs: list[FleetQueryRun] = []
    for _ in range(2):
        runner = two_robots(scene, poses)
        runs.append(runner.run_query("bed", time_limit_s=30.0))
    run = runs[0]
    finder, other = run.runs["robot0"], run.runs["robot1"]
    assert run.finder == "robot0" and run.time_to_find_s is not None and 0.0 < run.time_to_find_s < 30.0
    assert finder.status.outcome == "found" and finder.sim_time_s == pytest.approx(run.time_to_find_s)
    assert other.status.outcome == "found_by_other" and other.status.reason == "found by robot robot0"
    assert other.sim_time_s == pytest.approx(run.time_to_find_s)  # told in the step robot0 confirmed
    assert other.record.settled and other.trajectory[-1] == other.final_pose
    assert run.sim_time_s == pytest.approx(run.time_to_find_s)
    assert run.total_path_length_m == pytest.approx(finder.path_length_m + other.path_length_m)
    judgement = judge_run(finder, "bed", runner.cores.sim.robots["robot0"])
    assert judgement.success and judgement.outcome == "found"
    again = runs[1]  # same seeds, same results
    for robot in ("robot0", "robot1"):
        assert_same_run(run.runs[robot], again.runs[robot])


def test_without_coordination_each_robot_searches_on_until_its_own_end() -> None:
    """The uncoordinated arm: the same robots and shared memory, no claims and no found announcements."""
    scene = two_rooms(objects=[BED])
    runner = two_robots(scene, {"robot0": (5.0, 2.0, 0.0), "robot1": (1.0, 1.0, math.pi)}, enabled=False)
    run = runner.run_query("bed", time_limit_s=10.0)
    assert run.finder == "robot0" and run.runs["robot0"].status.outcome == "found"
    assert run.runs["robot1"].status.outcome != "found_by_other"
    assert run.runs["robot1"].sim_time_s > run.runs["robot0"].sim_time_s
    assert run.sim_time_s == run.runs["robot1"].sim_time_s  # the query lasts until the last robot ends


def test_bad_runner_settings_are_refused() -> None:
    cores = build_fleet_cores(fleet_config(), two_rooms(), 0)
    with pytest.raises(ValueError, match="step_s"):
        FleetRunner(cores, step_s=0.0)
    with pytest.raises(ValueError, match="render must be one of"):
        FleetRunner(cores, render="sometimes")  # type: ignore[arg-type]


def test_an_object_one_robot_mapped_is_in_the_other_robots_first_memory_answer() -> None:
    """robot1, behind a wall without a door, never sees the bed robot0 looks at from its first step."""
    bed = box(1, 3.0, 2.0, (1.0, 1.6, 0.5), category="bed", color_name="blue", color_rgb=(0.1, 0.2, 0.8))
    scene = two_rooms(door=False, objects=[bed])
    runner = two_robots(scene, {"robot0": (1.0, 2.0, 0.0), "robot1": (6.0, 2.0, 0.0)})
    first_answers: list[SearchNode] = []

    def on_step(now: float, statuses: dict[str, TaskStatus]) -> None:
        if not first_answers:
            first_answers.extend(runner.cores.coordinators["robot1"].world.memory_nodes)

    run = runner.run_query("bed", time_limit_s=2.0, on_step=on_step)
    assert run.runs["robot1"].max_visible_px.get(bed.id, 0) == 0  # robot1's camera never had it
    near_bed = [n for n in first_answers if math.hypot(n.position[0] - 3.0, n.position[1] - 2.0) < 1.0]
    assert near_bed, [n.position for n in first_answers]
    assert runner.cores.memory.stats().keyframes_integrated >= 2  # both robots' first frames


def claims_held(runner: FleetRunner, prompt: str, time_limit_s: float) -> list[tuple[float, float, float]]:
    """Steps at which both robots held a claim: (time, their distance, whether both claimed at once)."""
    c0, c1 = (runner.cores.coordinators[r] for r in ("robot0", "robot1"))
    held = []

    def on_step(now: float, statuses: dict[str, TaskStatus]) -> None:
        of_robot0, of_robot1 = c1.fleet.table.live(now), c0.fleet.table.live(now)
        if of_robot0 and of_robot1:
            a, b = of_robot0[0], of_robot1[0]
            held.append((now, math.dist(a.position[:2], b.position[:2]), float(a.since_s == b.since_s)))

    runner.run_query(prompt, time_limit_s=time_limit_s, on_step=on_step)
    return held


@pytest.mark.slow
def test_claims_keep_the_robots_off_each_others_goals() -> None:
    """Each robot hears the other's claims through the runner and leaves out what lies near them.

    With the default radius the two explore at once, never closer than the radius; with a radius that
    covers the home, one robot's claim keeps every goal from the other, so both hold a claim only
    while two claims made in the same tick are contested (the later robot gives way at its review).
    """
    scene = generate_scene(1)
    review_s = StackConfig().coordinator.behavior.replan_period_s
    near = claims_held(two_robots(scene), "piano", 15.0)  # no piano: the robots explore all along
    radius = StackConfig().coordinator.fleet.claim_radius_m
    assert len(near) > 50
    assert all(d > radius for _, d, at_once in near if not at_once)
    everywhere = claims_held(two_robots(scene, claim_radius_m=20.0), "piano", 15.0)
    assert all(at_once for _, _, at_once in everywhere)
    times = [t for t, _, _ in everywhere]
    runs = np.split(np.array(times), np.flatnonzero(np.diff(times) > 0.15) + 1) if times else []
    assert all(run[-1] - run[0] <= review_s + 0.1 for run in runs)

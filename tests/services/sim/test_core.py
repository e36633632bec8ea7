"""SimCore end to end: sensors, the SLAM map, navigation on it, collisions against true geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.common.geometry.grid import FREE, UNKNOWN
from sage.common.sim_truth import SimTruth
from sage.scenes.generator import generate_scene
from sage.services.sim.config import SimConfig
from sage.services.sim.core import SimCore, slide_along
from sage.services.sim.render import camera_pose

RADIUS = SimConfig().base.radius_m


def run(sim: SimCore, action: int, limit_s: float = 120.0, dt: float = 0.1) -> None:
    while sim.action_status(action).state == "running" and sim.time_s < limit_s:
        sim.step(dt)


def assert_never_inside_geometry(sim: SimCore) -> None:
    for x, y, _ in sim.trajectory:
        assert not sim.ground_truth.collides(x, y), (x, y)


def distance_to_divider(x: float, y: float) -> float:
    """Exact distance from a point to the two_rooms divider (x = 4 +- 0.05, door at y 1.55..2.45)."""
    dx = max(abs(x - 4.0) - 0.05, 0.0)
    dy = 0.0 if (y <= 1.55 or y >= 2.45) else min(y - 1.55, 2.45 - y)
    return math.hypot(dx, dy) if dx > 0 else dy


def test_goto_through_a_door_succeeds_and_measures_the_path(two_rooms) -> None:
    sim = SimCore(two_rooms(), SimConfig(start_pose=(1.0, 1.0, 0.0)), seed=0)
    action = sim.goto(6.5, 3.0, yaw=math.pi, timeout_s=90.0)
    run(sim, action)
    status = sim.action_status(action)
    assert status.state == "succeeded", status
    x, y, yaw = sim.base_pose()
    assert math.dist((x, y), (6.5, 3.0)) <= sim.config.navigation.xy_goal_tolerance_m
    assert abs(math.remainder(yaw - math.pi, 2 * math.pi)) <= sim.config.navigation.yaw_goal_tolerance_rad
    assert_never_inside_geometry(sim)
    assert min(distance_to_divider(px, py) for px, py, _ in sim.trajectory) >= RADIUS - 0.03
    chords = sum(math.dist(a[:2], b[:2]) for a, b in zip(sim.trajectory, sim.trajectory[1:], strict=False))
    assert chords <= sim.path_length_m <= 1.02 * chords
    assert status.path_length_m == pytest.approx(sim.path_length_m)
    assert sim.path_length_m >= math.dist((1.0, 1.0), (4.0, 2.0)) + math.dist((4.0, 2.0), (6.5, 3.0)) - 0.2


def test_unreachable_and_outside_goals_fail_cleanly(two_rooms) -> None:
    sim = SimCore(two_rooms(door=False), SimConfig(start_pose=(1.0, 1.0, 0.0)), seed=0)
    walled_in = sim.goto(6.0, 2.0, timeout_s=60.0)
    run(sim, walled_in)
    status = sim.action_status(walled_in)
    assert (status.state, status.reason) == ("failed", "no_path"), status
    outside = sim.goto(50.0, 2.0)
    assert (sim.action_status(outside).state, sim.action_status(outside).reason) == (
        "failed",
        "goal_outside_map",
    )
    assert_never_inside_geometry(sim)


def test_an_obstacle_the_lidar_cannot_see_closes_the_door_once_bumped(two_rooms, make_box) -> None:
    """A bar at 0.5 to 0.8 m across the door: above the scan plane, below the base's top."""
    bar = make_box(1, 4.0, 2.0, (0.5, 1.0, 0.3), z=0.5)
    sim = SimCore(two_rooms(objects=[bar]), SimConfig(start_pose=(2.0, 2.0, 0.0)), seed=0)
    action = sim.goto(6.0, 2.0, timeout_s=60.0)
    run(sim, action)
    status = sim.action_status(action)
    # the bump layer marks where the base ran into the bar, and the replan finds the door shut
    assert (status.state, status.reason) == ("failed", "no_path"), status
    assert_never_inside_geometry(sim)
    assert max(x for x, _, _ in sim.trajectory) < 4.0 - 0.25 - RADIUS + 0.05
    again = sim.goto(6.0, 2.0, timeout_s=60.0)
    assert (sim.action_status(again).state, sim.action_status(again).reason) == ("failed", "no_path")


def test_a_bumped_overhang_is_driven_around(room_scene, make_box) -> None:
    """A table top (0.6 to 0.7 m, no legs the lidar sees) in the middle of the way: bump, replan, pass."""
    top = make_box(1, 3.0, 2.0, (0.8, 1.2, 0.1), z=0.6)
    sim = SimCore(room_scene(objects=[top]), SimConfig(start_pose=(1.0, 2.0, 0.0)), seed=0)
    action = sim.goto(5.0, 2.0, timeout_s=90.0)
    run(sim, action)
    status = sim.action_status(action)
    assert status.state == "succeeded", status
    assert_never_inside_geometry(sim)
    assert any(abs(y - 2.0) > 0.6 + RADIUS for x, y, _ in sim.trajectory if abs(x - 3.0) < 0.1)


def test_a_blocked_move_keeps_only_its_part_along_the_obstacle() -> None:
    assert slide_along((1.0, 1.0), (1.05, 0.97), (1.0, 0.0)) == pytest.approx((1.05, 1.0))
    assert slide_along((1.0, 1.0), (1.0, 0.95), (1.0, 0.0)) == pytest.approx((1.0, 1.0))  # head-on
    assert slide_along((1.0, 1.0), (1.05, 1.02), (1.0, 0.0)) == pytest.approx((1.05, 1.02))  # moving away


def test_spin_turns_in_place(room_scene) -> None:
    sim = SimCore(room_scene(), SimConfig(start_pose=(3.0, 2.0, 0.0)), seed=0)
    action = sim.spin(math.pi / 2, timeout_s=10.0)
    run(sim, action)
    assert sim.action_status(action).state == "succeeded"
    assert sim.base_pose() == pytest.approx((3.0, 2.0, math.pi / 2), abs=1e-6)
    assert sim.path_length_m == 0.0
    assert sim.time_s == pytest.approx((math.pi / 2) / 1.5, abs=0.11)


def test_new_actions_preempt_and_cancel_ends_them(room_scene) -> None:
    sim = SimCore(room_scene(), SimConfig(start_pose=(1.0, 2.0, 0.0)), seed=0)
    first = sim.goto(5.0, 2.0)
    sim.step(0.5)
    second = sim.spin(1.0)
    assert (sim.action_status(first).state, sim.action_status(first).reason) == ("canceled", "preempted")
    assert sim.active_action == second
    assert sim.cancel(second).state == "canceled"
    assert sim.active_action is None
    pose = sim.base_pose()
    sim.step(1.0)
    assert sim.base_pose() == pose
    timeout = sim.goto(5.0, 2.0, timeout_s=0.5)
    run(sim, timeout)
    assert sim.action_status(timeout).state == "timeout"


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda s: s.goto(float("nan"), 1.0), "x must be finite"),
        (lambda s: s.goto("kitchen", 1.0), "x must be a number, got str"),
        (lambda s: s.goto(1.0, True), "y must be a number, got bool"),
        (lambda s: s.goto(1.0, 1.0, yaw=float("inf")), "yaw must be finite"),
        (lambda s: s.goto(1.0, 1.0, timeout_s=-1.0), "timeout_s must be positive"),
        (lambda s: s.goto(1.0, 1.0, timeout_s=None), None),
        (lambda s: s.spin(100.0), "angle_rad must lie within"),
        (lambda s: s.step(-0.1), "dt_s must not be negative"),
        (lambda s: s.reset((3.0, 2.0)), "a start pose is"),
        (lambda s: s.reset((0.02, 2.0, 0.0)), "inside an obstacle"),
    ],
)
def test_malformed_requests_get_clear_errors(room_scene, call, message: str | None) -> None:
    sim = SimCore(room_scene(), SimConfig(start_pose=(3.0, 2.0, 0.0)), seed=0)
    if message is None:
        call(sim)
        return
    with pytest.raises(ValueError, match=message):
        call(sim)


def test_rgbd_observation_is_consistent(two_rooms, make_box) -> None:
    scene = two_rooms(objects=[make_box(3, 2.5, 1.0, (0.5, 0.5, 1.0), category="wardrobe")])
    sim = SimCore(scene, SimConfig(start_pose=(1.0, 1.0, 0.0)), seed=0)
    obs = sim.render_rgbd()
    assert (
        obs.rgb.shape == (240, 320, 3)
        and obs.depth.shape == (240, 320)
        and obs.instance_ids.shape == (240, 320)
    )
    assert obs.K.shape == (3, 3) and obs.K.dtype == np.float64
    np.testing.assert_allclose(obs.T_map_cam, camera_pose((1.0, 1.0, 0.0), sim.config.camera))
    assert obs.stamp_s == 0.0 and obs.room_type == "bedroom"
    assert obs.categories == {3: "wardrobe"}
    assert isinstance(obs.truth(), SimTruth)
    assert sim.visible_pixels([3]) == {3: int((obs.instance_ids == 3).sum())}
    assert sim.visible_pixels([3], base_pose=(1.0, 1.0, math.pi)) == {3: 0}


def test_the_room_type_is_the_room_the_view_shows_not_the_cameras(two_rooms) -> None:
    sim = SimCore(two_rooms(), SimConfig(start_pose=(3.5, 2.0, 0.0)), seed=0)
    assert sim.ground_truth.room_at(3.5, 2.0).room_type == "bedroom"  # type: ignore[union-attr]
    assert sim.render_rgbd().room_type == "office"  # through the door
    assert sim.render_rgbd((3.5, 2.0, math.pi)).room_type == "bedroom"
    assert sim.render_rgbd((5.0, 2.0, 0.0)).room_type == "office"


def test_the_map_starts_from_one_scan_and_grows_at_its_rate(room_scene) -> None:
    sim = SimCore(room_scene(), SimConfig(start_pose=(3.0, 2.0, 0.0)), seed=0)
    occ = sim.occupancy()
    assert occ.grid.dtype == np.int8 and occ.resolution_m == 0.05
    iy, ix = sim.map_grid.to_cell(3.0, 2.0)
    assert occ.grid[iy, ix] == FREE and (occ.grid == UNKNOWN).any()
    assert sim.mapper.scans == 1
    sim.step(1.0)
    assert sim.mapper.scans == 3 and sim.time_s == pytest.approx(1.0)
    sim.reset()
    assert sim.mapper.scans == 1 and sim.time_s == 0.0 and sim.trajectory == [(3.0, 2.0, 0.0)]


def test_same_seed_same_run() -> None:
    scene = generate_scene(2)
    runs = []
    for seed in (5, 5, 6):
        sim = SimCore(scene, SimConfig(), seed=seed)
        start = sim.base_pose()
        action = sim.goto(start[0] + 0.5, start[1], timeout_s=10.0)
        run(sim, action, limit_s=10.0)
        runs.append((start, sim.trajectory, sim.action_status(action)))
    assert runs[0] == runs[1]
    assert runs[0][0] != runs[2][0]


def test_reaches_an_object_in_a_generated_home() -> None:
    scene = generate_scene(4)
    sim = SimCore(scene, SimConfig(), seed=3)
    gt = sim.ground_truth
    start = sim.base_pose()
    target = max(gt.instances.values(), key=lambda i: math.dist(i.centroid_xyz[:2], start[:2]))
    region = gt.success_mask([target.id])
    field = gt.distance_field(region)
    iy, ix = np.unravel_index(
        np.argmin(np.where(region, gt.distance_field(_cell(gt, start)), np.inf)), region.shape
    )
    goal = gt.grid.cell_center(int(iy), int(ix))
    action = sim.goto(*goal, timeout_s=240.0)
    run(sim, action, limit_s=240.0)
    assert sim.action_status(action).state == "succeeded", sim.action_status(action)
    assert_never_inside_geometry(sim)
    shortest = sim.geodesic_distance(start[:2], region)
    assert shortest == pytest.approx(gt.sample_field(field, start[:2]))
    assert sim.path_length_m >= shortest - 0.3


def _cell(gt, pose) -> np.ndarray:
    mask = np.zeros(gt.grid.shape, dtype=bool)
    mask[gt.grid.to_cell(pose[0], pose[1])] = True
    return mask


def test_pose_noise_smears_the_map_deterministically(room_scene) -> None:
    def occupied(noise_m: float, seed: int) -> np.ndarray:
        mapping = SimConfig().mapping.model_copy(
            update={"pose_noise_std_m": noise_m, "pose_noise_std_rad": 0.02}
        )
        sim = SimCore(room_scene(), SimConfig(start_pose=(3.0, 2.0, 0.0), mapping=mapping), seed=seed)
        sim.step(3.0)
        return sim.occupancy().grid == 100

    exact = SimCore(room_scene(), SimConfig(start_pose=(3.0, 2.0, 0.0)), seed=1)
    exact.step(3.0)
    noisy = occupied(0.05, 1)
    assert noisy.sum() > (exact.occupancy().grid == 100).sum()
    np.testing.assert_array_equal(noisy, occupied(0.05, 1))

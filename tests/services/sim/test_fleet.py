"""SimFleet: several robots in one home on one clock, each an obstacle to the others."""

from __future__ import annotations

import math

import numpy as np
import pydantic
import pytest

from sage.common.geometry.grid import OCCUPIED
from sage.scenes.generator import generate_scene
from sage.services.sim.adapter import SimServiceConfig
from sage.services.sim.config import CameraConfig, FleetConfig, LidarConfig, MappingConfig, SimConfig
from sage.services.sim.core import SimCore
from sage.services.sim.fleet import SimFleet
from sage.services.sim.render import AMBIENT, DIFFUSE

RADIUS = SimConfig().base.radius_m
NOISY = SimConfig(
    camera=CameraConfig(depth_noise_std_at_1m_m=0.01),
    lidar=LidarConfig(range_noise_std_m=0.02),
    mapping=MappingConfig(pose_noise_std_m=0.02, pose_noise_std_rad=0.01),
)


def two_robots(scene, a: tuple, b: tuple, **fleet) -> SimFleet:
    """Robots ``a`` and ``b`` at the given start poses."""
    poses = {"a": a, "b": b}
    return SimFleet(
        scene, SimConfig(), 0, ["a", "b"], FleetConfig(robots=["a", "b"], start_poses=poses, **fleet)
    )


def test_robot0_alone_is_simcore_bit_for_bit() -> None:
    """With every noise on, so that all four random streams are compared too."""
    scene = generate_scene(3)
    solo, fleet = SimCore(scene, NOISY, 7), SimFleet(scene, NOISY, 7)
    robot = fleet.robots["robot0"]
    x, y, _ = solo.base_pose()
    for sim in (solo, robot):
        sim.goto(x + 1.0, y + 0.5, timeout_s=20.0)
    for _ in range(60):
        solo.step(0.1)
        fleet.step(0.1)
    assert robot.trajectory == solo.trajectory and robot.path_length_m == solo.path_length_m > 0.5
    assert np.array_equal(robot.occupancy().grid, solo.occupancy().grid)
    mine, theirs = robot.render_rgbd(), solo.render_rgbd()
    for image in ("rgb", "depth", "instance_ids"):
        assert np.array_equal(getattr(mine, image), getattr(theirs, image)), image
    assert robot.action_status(1) == solo.action_status(1)


def test_robot0_starts_where_simcore_does_and_seeded_starts_lie_apart() -> None:
    scene = generate_scene(3)
    fleet = SimFleet(scene, SimConfig(), 4, ["r0", "r1", "r2"], FleetConfig(start_separation_m=2.0))
    poses = [core.base_pose() for core in fleet.robots.values()]
    assert poses[0] == SimCore(scene, SimConfig(), 4).base_pose()
    for i in range(3):
        for j in range(i):
            assert math.dist(poses[i][:2], poses[j][:2]) >= 2.0
    fleet.step(0.35)
    assert {core.time_s for core in fleet.robots.values()} == {
        fleet.time_s
    } and fleet.time_s == pytest.approx(0.35)


def test_seeded_starts_can_share_one_region_by_path_not_through_walls() -> None:
    """start_within_m is measured along navigable paths from robot0, so a robot behind a wall (close
    in a straight line, far by path) is not in robot0's region; robot0 itself does not move."""
    scene = generate_scene(3)
    config = SimConfig()
    fleet = SimFleet(
        scene, config, 4, ["r0", "r1", "r2"], FleetConfig(start_separation_m=1.0, start_within_m=3.0)
    )
    robots = list(fleet.robots.values())
    assert robots[0].base_pose() == SimCore(scene, config, 4).base_pose()
    gt = robots[0].ground_truth
    source = np.zeros(gt.grid.shape, dtype=bool)
    source[gt.grid.to_cell(*robots[0].base_pose()[:2])] = True
    field = gt.distance_field(source)
    for core in robots[1:]:
        x, y, _ = core.base_pose()
        assert field[gt.grid.to_cell(x, y)] <= 3.0
        assert min(math.dist((x, y), o.base_pose()[:2]) for o in robots if o is not core) >= 1.0


def test_a_start_region_too_small_for_the_fleet_is_refused_with_what_to_change() -> None:
    with pytest.raises(ValueError, match=r"start_separation_m or give fleet\.start_poses"):
        SimFleet(
            generate_scene(3),
            SimConfig(),
            4,
            ["r0", "r1"],
            FleetConfig(start_separation_m=2.0, start_within_m=0.5),
        )


def test_two_robots_cannot_pass_through_each_other(room_scene) -> None:
    """b stands in a's way, below the lidar's scan plane: only the motion check keeps a out of it (a
    grazes it and slides round, or stops)."""
    fleet = two_robots(room_scene(6.0, 4.0), (1.0, 2.0, 0.0), (3.0, 2.0, 0.0), body_height_m=0.2)
    a, b = fleet.robots["a"], fleet.robots["b"]
    action = a.goto(5.0, 2.0, timeout_s=30.0)
    while a.action_status(action).state == "running":
        fleet.step(0.1)
    gaps = [math.dist(p[:2], b.base_pose()[:2]) for p in a.trajectory]
    assert min(gaps) >= 2.0 * RADIUS
    assert min(gaps) < 2.0 * RADIUS + 0.05  # a did drive up to b
    assert b.base_pose() == (3.0, 2.0, 0.0)


def test_robots_meeting_head_on_never_overlap(room_scene) -> None:
    fleet = two_robots(room_scene(6.0, 4.0), (1.0, 2.0, 0.0), (5.0, 2.0, math.pi))
    a, b = fleet.robots["a"], fleet.robots["b"]
    goals = a.goto(5.0, 2.0, timeout_s=40.0), b.goto(1.0, 2.0, timeout_s=40.0)
    gaps = []
    while any(core.action_status(g).state == "running" for core, g in zip((a, b), goals, strict=True)):
        fleet.step(0.05)
        gaps.append(math.dist(a.base_pose()[:2], b.base_pose()[:2]))
    assert min(gaps) >= 2.0 * RADIUS
    assert not a.ground_truth.collides(*a.base_pose()[:2]) and not b.ground_truth.collides(*b.base_pose()[:2])


def test_each_robot_sees_the_other_in_its_map_and_camera_until_it_leaves(room_scene) -> None:
    scene = room_scene(6.0, 4.0)
    fleet = two_robots(scene, (1.5, 2.0, 0.0), (4.0, 2.0, math.pi))
    a, b = fleet.robots["a"], fleet.robots["b"]
    rim = a.map_grid.to_cell(4.0 - RADIUS + 0.01, 2.0)
    alone = SimCore(scene, SimConfig(start_pose=(1.5, 2.0, 0.0)), 0)
    assert a.occupancy().grid[rim] == OCCUPIED and alone.occupancy().grid[rim] != OCCUPIED

    seen, empty = a.render_rgbd(), alone.render_rgbd()
    row, col = seen.depth.shape[0] // 2, seen.depth.shape[1] // 2
    assert seen.depth[row, col] == pytest.approx(4.0 - 1.5 - RADIUS, abs=0.02)
    assert empty.depth[row, col] > 4.0  # the far wall
    assert seen.instance_ids[row, col] == 0
    shade = (AMBIENT + DIFFUSE * 1.0) * 255.0 * np.asarray(FleetConfig().body_color_rgb)
    assert np.allclose(seen.rgb[row, col], shade, atol=2)
    assert b.render_rgbd().depth[row, col] == pytest.approx(4.0 - 1.5 - RADIUS, abs=0.02)

    leave = b.goto(5.0, 3.5, timeout_s=30.0)
    while b.action_status(leave).state == "running":
        fleet.step(0.1)
    assert b.action_status(leave).state == "succeeded"
    fleet.step(10.0)  # a, idle, keeps scanning: its log-odds clear where b stood
    assert a.occupancy().grid[rim] != OCCUPIED


def test_a_robot_lower_than_the_camera_shows_its_top(room_scene) -> None:
    """Below the horizon, a camera 0.88 m up sees a 0.5 m body's side up close and its top disc beyond."""
    fleet = two_robots(room_scene(6.0, 4.0), (1.5, 2.0, 0.0), (4.0, 2.0, 0.0), body_height_m=0.5)
    a = fleet.robots["a"]
    obs = a.render_rgbd()
    col = obs.depth.shape[1] // 2
    fy, cy = obs.K[1, 1], obs.K[1, 2]
    mount = a.config.camera.mount_height_m
    front = 4.0 - 1.5 - RADIUS
    # a ray through row r drops (r + 0.5 - cy) / fy metres per metre of depth
    reach = {r: 1.0 / ((r + 0.5 - cy) / fy) for r in range(obs.depth.shape[0] // 2 + 1, obs.depth.shape[0])}
    top = [r for r, d in reach.items() if front < (mount - 0.5) * d < front + 2 * RADIUS]
    side = [r for r, d in reach.items() if (mount - 0.5) * d <= front < mount * d]
    assert top and side
    for r in top:  # the ray meets the plane z = 0.5 over the disc
        assert obs.depth[r, col] == pytest.approx((mount - 0.5) * reach[r], rel=1e-4)
        assert obs.instance_ids[r, col] == 0
    for r in side:
        assert obs.depth[r, col] == pytest.approx(front, abs=1e-3)


def test_a_fleet_changes_its_home_for_every_robot_at_once(room_scene, make_box) -> None:
    scene = room_scene(6.0, 4.0, [make_box(1, 3.0, 3.3, (0.6, 0.4, 0.8))])
    fleet = two_robots(scene, (1.0, 1.0, 0.0), (5.0, 1.0, 0.0))
    emptied = scene.model_copy(update={"objects": []})
    with pytest.raises(ValueError, match=r"SimFleet\.change_scene"):
        fleet.robots["a"].change_scene(emptied)
    fleet.change_scene(emptied)
    assert all(core.scene is emptied and core.world is fleet.world for core in fleet.robots.values())


@pytest.mark.parametrize(
    ("fleet", "message"),
    [
        ({"robots": ["a", "a"]}, "lists a more than once"),
        ({"robots": ["a"], "start_poses": {"b": (1.0, 1.0, 0.0)}}, "names b, not in fleet.robots"),
        ({"robots": ["not an id"]}, "robots.0"),
        ({"robots": [f"r{i}" for i in range(17)]}, "at most 16"),
        ({"start_separation_m": 0.0}, "start_separation_m"),
        ({"body_color_rgb": (2.0, 0.0, 0.0)}, "linear RGB in"),
        ({"start_poses": {}, "robots": ["a"], "extra": 1}, "extra"),
    ],
)
def test_bad_fleet_settings_are_rejected_by_name(fleet: dict, message: str) -> None:
    with pytest.raises(pydantic.ValidationError, match=message):
        SimServiceConfig.model_validate({"fleet": fleet})


def test_a_fleet_that_cannot_stand_is_refused_with_what_to_change(room_scene) -> None:
    scene = room_scene(6.0, 4.0)
    with pytest.raises(ValueError, match="need more than their diameter"):
        two_robots(scene, (1.0, 1.0, 0.0), (4.0, 1.0, 0.0), start_separation_m=0.3)
    with pytest.raises(ValueError, match=r"0\.20 m apart; two bases need more"):
        two_robots(scene, (1.0, 1.0, 0.0), (1.2, 1.0, 0.0))
    with pytest.raises(ValueError, match=r"sim\.start_pose places one robot"):
        SimFleet(scene, SimConfig(start_pose=(1.0, 1.0, 0.0)), 0, ["a", "b"])
    with pytest.raises(ValueError, match=r"lower fleet\.start_separation_m"):
        SimFleet(scene, SimConfig(), 0, ["a", "b"], FleetConfig(start_separation_m=15.0))
    with pytest.raises(ValueError, match="distinct robot ids"):
        SimFleet(scene, SimConfig(), 0, ["a", "a"])

"""Ground truth: instances, rooms, geodesic distances, success regions, collisions, visibility."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.common.geometry.camera import backproject
from sage.common.geometry.frames import camera_to_map
from sage.common.scene import MeshData, ObjectPose, Part, SceneObject
from sage.scenes.generator import generate_scene
from sage.services.sim.config import BaseConfig, GroundTruthConfig, SimConfig
from sage.services.sim.core import SimCore
from sage.services.sim.ground_truth import GroundTruth, visible_pixels


def _gt(scene, meshes=None) -> GroundTruth:
    return GroundTruth(scene, GroundTruthConfig(), BaseConfig(), meshes)


def _cell_mask(gt: GroundTruth, x: float, y: float) -> np.ndarray:
    mask = np.zeros(gt.grid.shape, dtype=bool)
    mask[gt.grid.to_cell(x, y)] = True
    return mask


def test_instances_carry_category_centroid_footprint_and_room(two_rooms, make_box) -> None:
    gt = _gt(two_rooms(objects=[make_box(7, 6.0, 1.0, (1.0, 0.5, 0.8), category="desk", yaw=math.pi / 2)]))
    info = gt.instances[7]
    assert (info.category, info.color_name, info.room_id, info.room_type) == ("desk", "red", 2, "office")
    np.testing.assert_allclose(info.centroid_xyz, (6.0, 1.0, 0.4), atol=1e-9)
    np.testing.assert_allclose(info.bbox_min_xyz, (5.75, 0.5, 0.0), atol=1e-9)
    assert sorted(info.footprint_xy) == sorted([(5.75, 0.5), (6.25, 0.5), (6.25, 1.5), (5.75, 1.5)])
    assert gt.instances_of("desk") == [info] and gt.instances_of("bed") == []
    assert gt.room_at(1.0, 1.0).room_type == "bedroom"  # type: ignore[union-attr]
    assert gt.room_at(-3.0, 1.0) is None


def test_geodesic_distance_in_an_open_room_is_the_straight_line(room_scene) -> None:
    gt = _gt(room_scene(width=6.0, height=4.0))
    d = gt.geodesic_distance((1.025, 2.025), _cell_mask(gt, 5.025, 2.025))
    assert d == pytest.approx(4.0, abs=1e-9)
    diagonal = gt.geodesic_distance((1.025, 1.025), _cell_mask(gt, 3.025, 3.025))
    assert diagonal == pytest.approx(2.0 * math.sqrt(2.0), abs=1e-9)


def test_geodesic_distance_goes_through_the_door_or_nowhere(two_rooms) -> None:
    open_home = _gt(two_rooms(door=True))
    d = open_home.geodesic_distance((1.0, 0.7), _cell_mask(open_home, 7.0, 0.7))
    assert math.dist((1.0, 0.7), (4.0, 2.0)) + math.dist((4.0, 2.0), (7.0, 0.7)) - 0.3 < d < 8.0
    closed = _gt(two_rooms(door=False))
    assert math.isinf(closed.geodesic_distance((1.0, 0.7), _cell_mask(closed, 7.0, 0.7)))
    with pytest.raises(ValueError, match="bool array of shape"):
        closed.distance_field(np.zeros((3, 3), dtype=bool))


def test_a_start_just_off_the_navigable_grid_snaps_to_it(room_scene) -> None:
    gt = _gt(room_scene())
    assert not gt.navigable[gt.grid.to_cell(0.2, 2.0)]
    d = gt.geodesic_distance((0.2, 2.0), _cell_mask(gt, 3.025, 2.025))
    assert 2.8 < d < 2.9
    assert math.isinf(gt.geodesic_distance((-5.0, 2.0), _cell_mask(gt, 3.025, 2.025)))


def test_success_region_surrounds_the_object_within_one_metre(room_scene, make_box) -> None:
    gt = _gt(room_scene(width=8.0, height=6.0, objects=[make_box(1, 4.0, 3.0, (1.0, 1.0, 1.0))]))
    region = gt.success_mask([1])
    assert gt.navigable[region].all()
    gx, gy = gt.grid.centers()
    dx = np.maximum(np.abs(gx - 4.0) - 0.5, 0.0)
    dy = np.maximum(np.abs(gy - 3.0) - 0.5, 0.0)
    distance = np.hypot(dx, dy)
    assert (distance[region] <= 1.0 + gt.grid.resolution_m).all()
    assert region[(distance < 0.9) & (distance > 0.3)].all()
    with pytest.raises(KeyError, match="no object instance with id 9"):
        gt.success_mask([9])


def test_collisions_use_the_true_geometry(room_scene, make_box) -> None:
    gt = _gt(room_scene(objects=[make_box(1, 3.0, 2.0, (0.6, 0.6, 0.5))]))
    assert gt.collides(3.0, 2.0)  # inside the box
    assert gt.collides(3.0 + 0.3 + 0.1, 2.0)  # 0.1 m from its face: closer than the 0.18 m radius
    assert not gt.collides(3.0 + 0.3 + 0.3, 2.0)
    assert gt.collides(0.1, 1.0)  # against the wall
    assert gt.collides(-1.0, 1.0)  # outside the home
    assert gt.clearance_at(1.0, 2.0) == pytest.approx(0.95, abs=0.05)


def test_overhangs_above_the_base_do_not_collide(room_scene, make_box) -> None:
    shelf = make_box(1, 3.0, 2.0, (0.6, 0.6, 0.2), z=1.5)
    gt = _gt(room_scene(objects=[shelf]))
    assert not gt.collides(3.0, 2.0)
    assert gt.footprint_mask([1])[gt.grid.to_cell(3.0, 2.0)]


def test_floor_coverings_are_driven_over_but_stay_instances(room_scene, make_box) -> None:
    """A rug (by category, however thick) and a 2 cm mat of unknown category (below the ground
    clearance) are no obstacles; a ceiling light entirely above the body does not collide either."""
    rug = make_box(1, 3.0, 2.0, (2.0, 1.5, 0.06), category="rug")
    mat = make_box(2, 1.0, 1.0, (0.6, 0.4, 0.02), category="object")
    light = make_box(3, 3.0, 2.0, (0.5, 0.5, 0.2), category="ceiling light", z=2.2)
    gt = _gt(room_scene(objects=[rug, mat, light]))
    assert not gt.obstacles[gt.grid.to_cell(3.0, 2.0)] and not gt.obstacles[gt.grid.to_cell(1.0, 1.0)]
    assert not gt.collides(3.0, 2.0) and not gt.collides(1.0, 1.0)
    assert gt.navigable[gt.grid.to_cell(3.0, 2.0)] and gt.navigable[gt.grid.to_cell(1.0, 1.0)]
    # still instances, still targets: the success region surrounds (and covers) the rug
    assert [i.id for i in gt.instances_of("rug")] == [1]
    assert gt.success_mask([1])[gt.grid.to_cell(3.0, 2.0)]
    # without the category rule the 6 cm rug would be an obstacle, the 2 cm mat still would not
    strict = GroundTruth(
        room_scene(objects=[rug, mat]), GroundTruthConfig(walkable_categories=()), BaseConfig()
    )
    assert strict.collides(3.0, 2.0) and not strict.collides(1.0, 1.0)


def test_a_rug_is_seen_by_the_camera_and_missed_by_the_lidar_and_the_map(room_scene, make_box) -> None:
    from sage.common.geometry.grid import OCCUPIED
    from sage.services.sim.config import SimConfig
    from sage.services.sim.core import SimCore

    sim = SimCore(
        room_scene(objects=[make_box(1, 3.0, 2.0, (2.0, 1.5, 0.012), category="rug")]), SimConfig(), 0
    )
    sim.reset((1.2, 2.0, 0.0))
    # the camera looks along +x, 0.88 m up: the rug fills the floor ahead
    assert sim.visible_pixels([1])[1] > 1000
    sim.update_map()
    assert not (sim.mapper.occupancy() == OCCUPIED)[sim.ground_truth.grid.to_cell(3.0, 2.0)]
    # the scan plane (0.25 m) passes over it: the beam ahead ends at the far wall, not the rug
    ahead = int(np.argmin(np.abs(sim.lidar.angles)))
    assert sim.lidar.scan((1.2, 2.0, 0.0))[ahead] > 3.0


def test_mesh_objects_have_footprints(room_scene) -> None:
    # a tetrahedron standing on its base: the footprint is a triangle inside its 1 x 1 m box
    mesh = MeshData(
        vertices=np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        triangles=np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]),
    )
    obj = SceneObject(
        id=1,
        category="sculpture",
        color_rgb=(0.5, 0.5, 0.5),
        pose=ObjectPose(x_m=3.0, y_m=2.0),
        parts=[Part(shape="mesh", size_m=(1.0, 1.0, 1.0), mesh_file="t.ply")],
    )
    gt = _gt(room_scene(objects=[obj]), {"t.ply": mesh})
    assert gt.obstacles[gt.grid.to_cell(2.7, 1.7)]  # near the right-angle corner
    assert not gt.obstacles[gt.grid.to_cell(3.4, 2.4)]  # beyond the slanted face
    assert gt.instances[1].centroid_xyz == pytest.approx((3.0, 2.0, 0.5))


def test_visible_pixels_count_instance_ids() -> None:
    image = np.zeros((4, 5), dtype=np.int32)
    image[0, :3] = 2
    image[3, 4] = 7
    assert visible_pixels([2, 7, 9], image) == {2: 3, 7: 1, 9: 0}
    assert visible_pixels([], image) == {}
    with pytest.raises(ValueError, match="int32 HxW"):
        visible_pixels([1], image.astype(np.int64))


def _room_type_by_room(gt: GroundTruth, depth: np.ndarray, K: np.ndarray, T: np.ndarray) -> str:
    """The definition ``room_type_in_view`` counts by: each sampled surface point's room, then per type."""
    rows, cols = np.mgrid[0 : depth.shape[0] : 4, 0 : depth.shape[1] : 4]
    z = depth[rows, cols]
    hit = np.isfinite(z) & (z > 0.0)
    if not hit.any():
        return ""
    points = camera_to_map(backproject(cols[hit], rows[hit], z[hit], K), T)
    rays = points - T[:3, 3]
    points -= 0.05 * rays / np.maximum(np.linalg.norm(rays, axis=1, keepdims=True), 1e-9)
    iy, ix = gt.grid.to_cells(points[:, :2])
    inside = (iy >= 0) & (iy < gt.grid.rows) & (ix >= 0) & (ix < gt.grid.cols)
    rooms = {r.id: r for r in gt.scene.rooms}
    counts: dict[str, int] = {}
    for rid, n in zip(*np.unique(gt.room_ids[iy[inside], ix[inside]], return_counts=True), strict=True):
        room = rooms.get(int(rid))
        if room is not None and room.room_type != "unknown":
            counts[room.room_type] = counts.get(room.room_type, 0) + int(n)
    return max(sorted(counts), key=lambda t: counts[t]) if counts else ""


@pytest.mark.parametrize("seed", [0, 7])
def test_the_room_type_in_view_counts_per_type_whatever_the_room_ids(seed: int) -> None:
    # generated homes, then the same home with huge room ids and one room of type "unknown"
    scene = generate_scene(seed)
    renumbered = scene.model_copy(
        update={
            "rooms": [
                r.model_copy(
                    update={"id": r.id * 1_000_003, "room_type": "unknown" if k == 1 else r.room_type}
                )
                for k, r in enumerate(scene.rooms)
            ],
            "doors": [
                d.model_copy(update={"room_ids": tuple(i * 1_000_003 for i in d.room_ids)})
                for d in scene.doors
            ],
        }
    )
    for home in (scene, renumbered):
        sim = SimCore(home, SimConfig(), seed=seed)
        types = set()
        for _ in range(25):
            sim.reset()
            frame = sim.render_rgbd()
            expected = _room_type_by_room(sim.ground_truth, frame.depth, frame.K, frame.T_map_cam)
            assert frame.room_type == expected
            types.add(expected)
        assert len(types) >= 2  # the views were of several rooms

"""Ray-cast RGB-D: depth against analytic distances, the pixel-centre convention, ids, noise, range."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.services.sim.config import CameraConfig
from sage.services.sim.raycast import SceneRaycaster
from sage.services.sim.render import RgbdRenderer, camera_pose


@pytest.fixture
def box_ahead(room_scene, make_box):
    """A 2 m cube whose front face is 3 m ahead of a camera at (1, 5) looking along +x."""
    return room_scene(width=10.0, height=10.0, objects=[make_box(1, 5.0, 5.0, (2.0, 2.0, 2.0))])


def _lift(depth: np.ndarray, K: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Map-frame points of every pixel (docs/architecture.md: pixel centres at u + 0.5)."""
    h, w = depth.shape
    u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    rays = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(K).T
    p_cam = rays * depth[..., None]
    return p_cam @ T[:3, :3].T + T[:3, 3]


def test_intrinsics_follow_the_field_of_view(box_ahead) -> None:
    K = RgbdRenderer(SceneRaycaster(box_ahead), CameraConfig()).K
    assert K[0, 0] == pytest.approx(160.0 / math.tan(math.radians(39.5)))
    assert K[1, 1] == K[0, 0] and (K[0, 2], K[1, 2]) == (160.0, 120.0)


def test_camera_looks_along_the_heading_at_mount_height() -> None:
    T = camera_pose((1.0, 2.0, math.pi / 2), CameraConfig())
    np.testing.assert_allclose(T[:3, 2], [0.0, 1.0, 0.0], atol=1e-12)  # optical z forward
    np.testing.assert_allclose(T[:3, 1], [0.0, 0.0, -1.0], atol=1e-12)  # image y down
    np.testing.assert_allclose(T[:3, 0], [1.0, 0.0, 0.0], atol=1e-12)  # image x right
    np.testing.assert_allclose(T[:3, 3], [1.0, 2.0, 0.88])
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)


def test_depth_of_a_box_matches_the_analytic_distance(box_ahead) -> None:
    renderer = RgbdRenderer(SceneRaycaster(box_ahead), CameraConfig())
    T = camera_pose((1.0, 5.0, 0.0), CameraConfig())
    images = renderer.render(T)
    assert images.rgb.shape == (240, 320, 3) and images.rgb.dtype == np.uint8
    assert images.depth.dtype == np.float32 and images.instance_ids.dtype == np.int32
    on_box = images.instance_ids == 1
    assert on_box[120, 160] and on_box.sum() > 1000
    # the front face (x = 4) is fronto-parallel: every pixel on it has depth exactly 3 m
    np.testing.assert_allclose(images.depth[on_box], 3.0, atol=1e-3)
    points = _lift(images.depth, renderer.K, T)
    np.testing.assert_allclose(points[on_box][:, 0], 4.0, atol=1e-3)
    assert np.all(np.abs(points[on_box][:, 1] - 5.0) <= 1.0 + 1e-3)
    assert np.all((points[on_box][:, 2] >= -1e-3) & (points[on_box][:, 2] <= 2.0 + 1e-3))
    # the box face looks straight at the camera: full Lambertian brightness of its albedo
    np.testing.assert_allclose(images.rgb[120, 160], [204, 25, 25], atol=2)


def test_structure_has_id_zero_and_lifts_onto_its_plane(box_ahead) -> None:
    renderer = RgbdRenderer(SceneRaycaster(box_ahead), CameraConfig())
    T = camera_pose((1.0, 5.0, math.pi), CameraConfig())  # facing the wall at x = 0 (surface x = 0.05)
    images = renderer.render(T)
    assert not images.instance_ids.any()
    points = _lift(images.depth, renderer.K, T)
    wall = (points[..., 2] > 0.05) & (points[..., 2] < 2.45)
    np.testing.assert_allclose(points[wall][:, 0], 0.05, atol=1e-3)
    # looking along +y down the free side of the room, the bottom row sees the floor
    floor = renderer.render(camera_pose((1.0, 2.0, math.pi / 2), CameraConfig())).depth[-1, 160]
    assert floor == pytest.approx(0.88 * renderer.K[1, 1] / (239.5 - 120.0), abs=1e-3)


def test_depth_beyond_range_reads_zero(box_ahead) -> None:
    renderer = RgbdRenderer(SceneRaycaster(box_ahead), CameraConfig(max_depth_m=2.5))
    images = renderer.render(camera_pose((1.0, 5.0, 0.0), CameraConfig()))
    assert images.instance_ids[120, 160] == 1  # still seen in colour
    assert images.depth[120, 160] == 0.0
    assert images.depth.max() <= 2.5


def test_depth_noise_grows_with_depth_and_is_seeded(box_ahead) -> None:
    config = CameraConfig(depth_noise_std_at_1m_m=0.01)
    renderer = RgbdRenderer(SceneRaycaster(box_ahead), config)
    T = camera_pose((1.0, 5.0, 0.0), config)
    first = renderer.render(T, np.random.default_rng(5))
    again = renderer.render(T, np.random.default_rng(5))
    np.testing.assert_array_equal(first.depth, again.depth)
    on_box = first.instance_ids == 1
    error = first.depth[on_box] - 3.0
    assert abs(error.mean()) < 0.01
    assert error.std() == pytest.approx(0.01 * 3.0**2, rel=0.15)


def test_bad_camera_pose_is_refused(box_ahead) -> None:
    renderer = RgbdRenderer(SceneRaycaster(box_ahead), CameraConfig())
    with pytest.raises(ValueError, match="T_map_cam must be finite"):
        renderer.render(np.full((4, 4), np.nan))
    with pytest.raises(ValueError, match="T_map_cam's rotation block has determinant -1"):
        renderer.render(np.diag([1.0, 1.0, -1.0, 1.0]))

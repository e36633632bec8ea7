"""The raster renderer against the ray caster (the reference) and against analytic depth.

Parity (docs/simulator.md, "Camera backends"): on both generated layouts (corridor and partition) and on
hand-built scenes with and without a ceiling, from several poses each, depth within 1 mm and equal ids
on at least 99 % of the pixels away from edges (tests/render_parity.py says what an edge is).
"""

from __future__ import annotations

import math
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from render_parity import parity
from scene_helpers import box, room_scene, two_rooms

from sage.common.scene import ObjectPose, Part, SceneObject
from sage.scenes.generator import generate_scene
from sage.services.sim.config import CameraConfig, SimConfig
from sage.services.sim.core import SimCore
from sage.services.sim.raster import RasterRenderer
from sage.services.sim.raycast import SceneRaycaster
from sage.services.sim.render import RgbdRenderer, camera_pose

POSES_PER_SCENE = 6


def _poses_of(sim: SimCore, count: int) -> list[np.ndarray]:
    poses = []
    for _ in range(count):
        sim.reset()
        poses.append(sim.camera_pose())
    return poses


@pytest.mark.parametrize(("seed", "hallway"), [(0, False), (1, True)], ids=["partition", "corridor"])
def test_generated_homes_render_alike(seed: int, hallway: bool) -> None:
    scene = generate_scene(seed)
    assert any(room.room_type == "hallway" for room in scene.rooms) == hallway  # the layout it stands for
    sim = SimCore(scene, SimConfig(renderer="raster"), seed=seed)
    assert isinstance(sim.renderer, RasterRenderer)
    reference = RgbdRenderer(sim.raycaster, sim.config.camera)
    for T in _poses_of(sim, POSES_PER_SCENE):
        result = parity(reference.render(T), sim.renderer.render(T))
        assert result.holds(), result
        assert result.rgb_mean_abs < 0.5, result


def _cylinder(object_id: int, x: float, y: float) -> SceneObject:
    return SceneObject(
        id=object_id,
        category="plant",
        color_name="green",
        color_rgb=(0.1, 0.7, 0.2),
        pose=ObjectPose(x_m=x, y_m=y, z_m=0.0, yaw_rad=0.0),
        parts=[Part(shape="cylinder", size_m=(0.5, 0.5, 1.2))],
    )


@pytest.mark.parametrize("ceiling", [True, False])
def test_hand_built_scenes_render_alike(ceiling: bool) -> None:
    objects = [box(1, 3.0, 2.0, (0.8, 0.6, 0.9), yaw=0.4), _cylinder(2, 1.2, 3.0)]
    objects.append(box(3, 4.5, 1.0, (1.0, 0.5, 0.02), category="rug", color_rgb=(0.5, 0.4, 0.3)))
    config = CameraConfig()
    for scene in (room_scene(objects=objects), two_rooms(objects=objects)):
        scene = scene.model_copy(update={"ceiling": ceiling})
        caster = SceneRaycaster(scene)
        reference, raster = RgbdRenderer(caster, config), RasterRenderer(caster, config)
        for yaw in np.linspace(-math.pi, math.pi, POSES_PER_SCENE, endpoint=False):
            T = camera_pose((0.7, 0.8, float(yaw)), config)
            result = parity(reference.render(T), raster.render(T))
            assert result.holds(), (scene.name, yaw, result)
        if not ceiling:  # above the walls: pixels without a surface read depth 0 and id 0 in both
            T = camera_pose((0.7, 0.8, 0.5), config)
            sky = reference.render(T).depth == 0.0
            images = raster.render(T)
            assert sky.sum() > 1000 and (images.depth[sky] == 0.0).mean() > 0.99
            assert (images.instance_ids[sky] == 0).all()


def test_depth_and_colour_of_a_box_match_the_analytic_values() -> None:
    scene = room_scene(width=10.0, height=10.0, objects=[box(1, 5.0, 5.0, (2.0, 2.0, 2.0))])
    raster = RasterRenderer(SceneRaycaster(scene), CameraConfig())
    images = raster.render(camera_pose((1.0, 5.0, 0.0), CameraConfig()))
    assert images.rgb.shape == (240, 320, 3) and images.rgb.dtype == np.uint8
    assert images.depth.dtype == np.float32 and images.instance_ids.dtype == np.int32
    on_box = images.instance_ids == 1
    assert on_box[120, 160] and on_box.sum() > 1000
    np.testing.assert_allclose(images.depth[on_box], 3.0, atol=1e-4)  # the fronto-parallel face at x = 4
    np.testing.assert_array_equal(images.rgb[120, 160], [204, 25, 25])  # full Lambertian brightness


def test_beyond_range_reads_no_return_and_noise_draws_match() -> None:
    scene = room_scene(width=10.0, height=4.0)
    config = CameraConfig(max_depth_m=5.0, depth_noise_std_at_1m_m=0.01)
    caster = SceneRaycaster(scene)
    reference, raster = RgbdRenderer(caster, config), RasterRenderer(caster, config)
    T = camera_pose((0.5, 2.0, 0.0), config)
    a = reference.render(T, np.random.default_rng(7))
    b = raster.render(T, np.random.default_rng(7))
    assert (b.depth[120, 120:200] == 0.0).all()  # the middle of the image sees the end wall 9.45 m away
    assert ((b.depth > 0.0) & (b.depth <= 5.0)).mean() > 0.3  # the floor and side walls within range
    assert parity(a, b).holds()


def test_each_thread_renders_with_its_own_context() -> None:
    """The sim service builds its core on one thread and renders on its camera loop's thread."""
    caster = SceneRaycaster(room_scene(objects=[box(1, 3.0, 2.0, (0.8, 0.6, 0.9))]))
    raster = RasterRenderer(caster, CameraConfig())
    T = camera_pose((1.0, 2.0, 0.0), CameraConfig())
    here = raster.render(T)
    there: list[np.ndarray] = []
    worker = threading.Thread(target=lambda: there.append(raster.render(T).instance_ids))
    worker.start()
    worker.join(30.0)
    assert there and np.array_equal(there[0], here.instance_ids) and (here.instance_ids == 1).any()


def test_an_unknown_renderer_is_refused() -> None:
    with pytest.raises(ValueError, match="renderer"):
        SimConfig.model_validate({"renderer": "pathtracer"})


def test_torch_s_compiler_loads_after_the_renderer() -> None:
    """Mesa's llvmpipe and triton each carry an LLVM; triton loaded second used to crash the process."""
    script = (
        "from scene_helpers import room_scene\n"
        "from sage.services.sim.config import CameraConfig\n"
        "from sage.services.sim.raster import RasterRenderer\n"
        "from sage.services.sim.raycast import SceneRaycaster\n"
        "from sage.services.sim.render import camera_pose\n"
        "RasterRenderer(SceneRaycaster(room_scene()), CameraConfig()).render(camera_pose((1, 2, 0), CameraConfig()))\n"
        "import torch._dynamo\n"
        "print('loaded')\n"
    )
    tests = Path(__file__).resolve().parents[2]
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, cwd=tests, check=False
    )
    assert done.returncode == 0 and done.stdout.strip() == "loaded", done.stderr[-2000:]


def _resident_mib() -> float:
    return int(Path("/proc/self/status").read_text().split("VmRSS:")[1].split()[0]) / 1024


def test_a_dropped_renderer_frees_its_gl_context() -> None:
    """Every episode and every change of a changing home builds a new renderer; each used to keep its
    EGL context and buffers (about 6 MB) for the life of the process."""
    sim = SimCore(generate_scene(0), SimConfig(renderer="raster"), seed=0)
    sim.render_rgbd()
    before = _resident_mib()
    for _ in range(20):
        sim.change_scene(sim.scene)
        sim.render_rgbd()
    assert _resident_mib() - before < 40.0  # 20 kept contexts would be about 120 MB

"""End to end: worlds and maps written into tmp_path, imported, written, loaded and rendered by the sim."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from render_parity import parity

from sage.common.scene import load_meshes, load_scene
from sage.scenes.importers.cli import add_commands
from sage.scenes.importers.config import ImportConfig
from sage.scenes.importers.files import REPORT_FILE, write_scene
from sage.scenes.importers.labels import CategoryLabeler
from sage.scenes.importers.pipelines import ImportResult, import_map, import_sdf
from sage.scenes.importers.problems import SceneImportError
from sage.services.sim.config import CameraConfig
from sage.services.sim.raster import RasterRenderer
from sage.services.sim.raycast import SceneRaycaster
from sage.services.sim.render import RgbdRenderer, camera_pose

WALL = '<link name="{n}"><pose>{x} {y} 1.25 0 0 {yaw}</pose><visual name="v"><geometry><box><size>{l} 0.2 2.5</size></box></geometry></visual></link>'


def house_world(
    root: Path,
    obj_writer: Callable[..., None],
    stl_writer: Callable[..., None],
    model_writer: Callable[..., Path],
    world_writer: Callable[..., Path],
    box_mesh: tuple[np.ndarray, np.ndarray],
    extra: str = "",
) -> tuple[Path, list[Path]]:
    """A walled 5.4 x 5 m room with a sofa (.obj, model dir A), a fridge (.stl, dir B) and an inline table
    of primitives, beside a closed storeroom holding a lamp; returns the world file and the search path."""
    a, b = root / "models_a", root / "models_b"
    sofa = model_writer(
        a,
        "sofa",
        """<model name="sofa"><link name="l"><visual name="v">
        <geometry><mesh><uri>model://sofa/meshes/sofa.obj</uri><scale>2 0.9 0.8</scale></mesh></geometry>
        </visual></link></model>""",
    )
    obj_writer(sofa / "meshes" / "sofa.obj", *box_mesh, kd=(0.1, 0.2, 0.8))
    fridge = model_writer(
        b,
        "fridge",
        """<model name="fridge"><link name="l"><pose>0 0 0 0 0 0</pose><visual name="v">
        <geometry><mesh><uri>model://fridge/meshes/fridge.stl</uri><scale>0.7 0.7 1.8</scale></mesh></geometry>
        <material><diffuse>0.9 0.9 0.9 1</diffuse></material></visual></link></model>""",
    )
    stl_writer(fridge / "meshes" / "fridge.stl", *box_mesh)
    walls = "".join(
        WALL.format(n=f"w{k}", x=x, y=y, yaw=yaw, l=length)
        for k, (x, y, yaw, length) in enumerate(
            [
                (4, 0, 0, 8.2),
                (4, 5, 0, 8.2),
                (0, 2.5, 1.5707963267948966, 5.2),
                (8, 2.5, 1.5707963267948966, 5.2),
                # a partition without a door closes off a storeroom x in [5.6, 7.9]
                (5.5, 2.5, 1.5707963267948966, 5.2),
            ]
        )
    )
    world = world_writer(
        root / "house.world",
        f"""<physics type="ode"/><light name="sun" type="directional"/>
        <model name="house_walls"><static>true</static>{walls}</model>
        <include><uri>model://sofa</uri><name>living_sofa</name><pose>1.5 1.0 0 0 0 0</pose></include>
        <include><uri>model://fridge</uri><pose>4.0 3.0 0 0 0 1.5707963267948966</pose></include>
        <model name="dining_table"><pose>2.5 3.5 0 0 0 0</pose>
          <link name="top"><pose>0 0 0.73 0 0 0</pose><visual name="v"><geometry><box><size>1.2 0.8 0.04</size></box></geometry>
            <material><script><name>Gazebo/Wood</name></script></material></visual></link>
          <link name="leg"><pose>0 0 0.355 0 0 0</pose><visual name="v"><geometry><cylinder><radius>0.05</radius><length>0.71</length></cylinder></geometry></visual></link>
          <link name="knob"><pose>0.5 0 0.8 0 0 0</pose><visual name="v"><geometry><sphere><radius>0.05</radius></sphere></geometry></visual></link>
        </model>
        <model name="closet_lamp"><pose>6.75 2.5 0 0 0 0</pose><link name="l"><visual name="v"><geometry>
          <cylinder><radius>0.15</radius><length>1.5</length></cylinder></geometry></visual></link></model>
        {extra}""",
    )
    return world, [a, b]


@pytest.fixture
def house(
    tmp_path: Path,
    obj_writer: Callable[..., None],
    stl_writer: Callable[..., None],
    model_writer: Callable[..., Path],
    world_writer: Callable[..., Path],
    box_mesh: tuple[np.ndarray, np.ndarray],
) -> Callable[[str], tuple[Path, list[Path]]]:
    def build(extra: str = "") -> tuple[Path, list[Path]]:
        return house_world(tmp_path, obj_writer, stl_writer, model_writer, world_writer, box_mesh, extra)

    return build


def render_at(scene_dir: Path, pose: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    scene = load_scene(scene_dir)
    renderer = RgbdRenderer(SceneRaycaster(scene, load_meshes(scene, scene_dir)), CameraConfig())
    images = renderer.render(camera_pose(pose, CameraConfig()))
    return images.instance_ids, images.depth


def object_id(result: ImportResult, category: str) -> int:
    return next(o.id for o in result.report.objects if o.category == category)


def test_the_raster_renderer_draws_an_imported_world_as_the_ray_caster_does(
    tmp_path: Path, house: Callable[[str], tuple[Path, list[Path]]], labeler: CategoryLabeler
) -> None:
    """Mesh parts (.obj, .stl) and primitives from an SDF world: parity of docs/simulator.md."""
    world, paths = house("")
    out = tmp_path / "scene"
    result = import_sdf(world, paths, ImportConfig(), labeler)
    write_scene(result.assembled, result.report, out)
    scene = load_scene(out)
    caster, config = SceneRaycaster(scene, load_meshes(scene, out)), CameraConfig()
    reference, raster = RgbdRenderer(caster, config), RasterRenderer(caster, config)
    for x, y in [(1.5, 3.0), (3.0, 2.5), (4.5, 1.2)]:
        for yaw in (0.0, math.pi / 2, math.pi, -math.pi / 2, 2.5):
            T = camera_pose((x, y, yaw), config)
            check = parity(reference.render(T), raster.render(T))
            assert check.holds(), (x, y, yaw, check)


def test_an_imported_world_renders_its_objects_where_they_stand(
    tmp_path: Path, house: Callable[[str], tuple[Path, list[Path]]], labeler: CategoryLabeler
) -> None:
    world, paths = house("")
    result = import_sdf(world, paths, ImportConfig(), labeler)
    out = tmp_path / "scene"
    write_scene(result.assembled, result.report, out)
    categories = sorted(o.category for o in result.report.objects)
    assert categories == ["lamp", "refrigerator", "sofa", "table"]
    fridge = object_id(result, "refrigerator")
    # camera 0.88 m up at (1.5, 3.0) looking along +x: the fridge (0.7 x 0.7 m around (4, 3), turned by
    # 90°, still a square) shows its face at x = 4 - 0.35 = 3.65, 2.15 m ahead, in the image centre
    ids, depth = render_at(out, (1.5, 3.0, 0.0))
    assert ids[120, 160] == fridge
    assert depth[120, 160] == pytest.approx(2.15, abs=1e-3)
    # turning to face -y from (1.5, 3.0): the sofa (2 x 0.9 m around (1.5, 1.0), 0.8 m tall) is below
    # the optical axis; its front face at y = 1.45 is 1.55 m away, seen at rows below the centre
    sofa = object_id(result, "sofa")
    ids, depth = render_at(out, (1.5, 3.0, -math.pi / 2))
    row = 120 + 40
    assert ids[row, 160] == sofa
    assert depth[row, 160] == pytest.approx(1.55, abs=1e-3)
    # walls are structure: instance 0 where the camera looks at one
    ids, _ = render_at(out, (3.0, 2.5, math.pi / 2))
    assert ids[60, 160] == 0


def test_the_import_report_says_what_is_reachable(
    tmp_path: Path, house: Callable[[str], tuple[Path, list[Path]]], labeler: CategoryLabeler
) -> None:
    world, paths = house("")
    result = import_sdf(world, paths, ImportConfig(), labeler)
    write_scene(result.assembled, result.report, tmp_path / "scene")
    report = json.loads((tmp_path / "scene" / REPORT_FILE).read_text())
    by_category = {o["category"]: o for o in report["objects"]}
    # the lamp stands in the closed storeroom, 1.2 m from the far side of its partition: no cell of
    # the main room (where the robot starts) lies within 1 m of it
    assert report["unreachable_ids"] == [by_category["lamp"]["id"]]
    assert all(by_category[c]["reachable"] for c in ("sofa", "refrigerator", "table"))
    assert (
        by_category["sofa"]["label_method"] == "table"
        and by_category["sofa"]["matched_name"] == "living_sofa"
    )
    assert report["structure"] == ["world[test_world]/model[house_walls]"]
    # the main room's 5.3 x 4.8 m less a 0.18 m (base radius) band along the walls and around the
    # sofa, fridge and table: about 25.4 - 3.6 - 3.0 - 1.1 - 1.8 = 15.9 m²
    assert report["navigable_area_m2"] == pytest.approx(15.9, abs=1.0)
    scene = load_scene(tmp_path / "scene")
    # the table's top and leg stay exact primitives, its knob (a sphere) is a mesh
    table = scene.object_by_id(by_category["table"]["id"])
    assert sorted(p.shape for p in table.parts) == ["box", "cylinder", "mesh"]
    assert table.color_name == "light brown"


def test_keep_going_imports_the_rest_and_reports_the_problem(
    tmp_path: Path, house: Callable[[str], tuple[Path, list[Path]]], labeler: CategoryLabeler
) -> None:
    broken = """<model name="chair_9"><link name="l"><visual name="v"><geometry>
      <mesh><uri>model://sofa/meshes/chair.dae</uri></mesh></geometry></visual></link></model>"""
    world, paths = house(broken)
    with pytest.raises(
        SceneImportError, match=r"house\.world: .*model\[chair_9\]/link\[l\]/visual\[v\]/geometry/mesh"
    ):
        import_sdf(world, paths, ImportConfig(), labeler)
    result = import_sdf(world, paths, ImportConfig(), labeler, keep_going=True)
    assert len(result.report.objects) == 4
    assert result.report.without_geometry == ["world[test_world]/model[chair_9]"]
    (problem,) = result.report.problems
    assert problem.severity == "error" and "chair.dae" in problem.message and problem.file == str(world)


def write_map(root: Path) -> Path:
    """A room x in [0, 5], y in [0, 4] on 0.05 m cells, walls two cells thick, unknown outside.

    The image (6 x 5 m from (-0.5, -0.5)) has its row 0 at the top: grid row iy is image row 99 - iy.
    """
    from PIL import Image

    image = np.full((100, 120), 205, dtype=np.uint8)
    image[8:92, 8:112] = 0
    image[10:90, 10:110] = 254
    Image.fromarray(image, mode="L").save(root / "plan.pgm")
    (root / "plan.yaml").write_text(
        "image: plan.pgm\nresolution: 0.05\norigin: [-0.5, -0.5, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n"
    )
    return root / "plan.yaml"


def test_an_imported_map_renders_and_reports(tmp_path: Path, labeler: CategoryLabeler) -> None:
    plan = write_map(tmp_path)
    (tmp_path / "objects.json").write_text(
        json.dumps(
            {
                "objects": [
                    {
                        "category": "bed",
                        "x": 3.0,
                        "y": 2.0,
                        "yaw": 0.0,
                        "size": [2.0, 1.6, 0.5],
                        "color": [0.9, 0.9, 0.9],
                    },
                    {"category": "toilet", "x": 0.6, "y": 3.2},
                ],
                "rooms": [{"room_type": "bedroom", "polygon": [[0, 0], [5, 0], [5, 4], [0, 4]]}],
            }
        )
    )
    result = import_map(plan, ImportConfig(), labeler, tmp_path / "objects.json")
    write_scene(result.assembled, result.report, tmp_path / "scene")
    scene = load_scene(tmp_path / "scene")
    assert [r.room_type for r in scene.rooms] == ["bedroom"]
    # the whole unknown ring and the walls become a handful of boxes, not one per cell
    assert len(scene.walls) <= 16
    assert not result.report.unreachable_ids and len(result.report.objects) == 2
    # camera 0.88 m up at (0.8, 2.0) looking +x, f = 160 / tan(39.5°) = 194.1 px: at row 200 the ray
    # drops (200.5 - 120) / 194.1 = 0.415 m per metre, so at the bed's side face (x = 2, 1.2 m ahead)
    # it is 0.88 - 0.50 = 0.38 m up, below the bed's 0.5 m top
    ids, depth = render_at(tmp_path / "scene", (0.8, 2.0, 0.0))
    assert ids[200, 160] == 1
    assert depth[200, 160] == pytest.approx(1.2, abs=1e-3)
    # the centre ray passes over the bed to the far wall's inner face at x = 5.0, 4.2 m ahead: structure
    assert ids[120, 160] == 0 and depth[120, 160] == pytest.approx(4.2, abs=1e-3)


def run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    add_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return int(args.func(args))


@pytest.mark.slow
def test_the_commands_write_scenes_with_the_real_text_encoder(
    tmp_path: Path, house: Callable[[str], tuple[Path, list[Path]]], monkeypatch: pytest.MonkeyPatch
) -> None:
    world, (a, b) = house("")
    labels = tmp_path / "labels.yaml"
    labels.write_text("closet_lamp: plant\n")
    monkeypatch.setenv("GAZEBO_MODEL_PATH", str(b))
    code = run_cli(
        ["import-sdf", str(world), "--models", str(a), "--labels", str(labels), "--out", str(tmp_path / "s1")]
    )
    assert code == 0
    report = json.loads((tmp_path / "s1" / REPORT_FILE).read_text())
    assert sorted(o["category"] for o in report["objects"]) == ["plant", "refrigerator", "sofa", "table"]
    assert run_cli(["import-map", str(write_map(tmp_path)), "--out", str(tmp_path / "s2")]) == 0
    assert load_scene(tmp_path / "s2").objects == []
    # without --keep-going a missing model is an error exit, with the file and element logged
    monkeypatch.delenv("GAZEBO_MODEL_PATH")
    assert run_cli(["import-sdf", str(world), "--models", str(a), "--out", str(tmp_path / "s3")]) == 1
    assert not (tmp_path / "s3").exists()


@pytest.mark.slow
def test_the_synchronous_stack_runs_a_query_in_an_imported_world(
    tmp_path: Path, house: Callable[[str], tuple[Path, list[Path]]], labeler: CategoryLabeler
) -> None:
    from sage.runner import SyncRunner
    from sage.stack import StackConfig, build_cores, load_scene_dir

    world, paths = house("")
    result = import_sdf(world, paths, ImportConfig(), labeler)
    write_scene(result.assembled, result.report, tmp_path / "scene")
    scene, meshes = load_scene_dir(tmp_path / "scene")
    runner = SyncRunner(build_cores(StackConfig(), scene, seed=0, meshes=meshes))
    run = runner.run_query("refrigerator", time_limit_s=20.0)
    assert run.status.done and run.sim_time_s > 0.0 and run.final_frame is not None

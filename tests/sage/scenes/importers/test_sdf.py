"""Reading SDF worlds: pose composition, model:// resolution, meshes and primitives, errors."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from sage.scenes.importers.pipelines import model_search_path
from sage.scenes.importers.problems import ProblemLog, SceneImportError
from sage.scenes.importers.sdf import ImportedModel, ImportedWorld, read_world
from sage.scenes.importers.transforms import apply

# one triangle whose first vertex is the point the pose tests follow
TRIANGLE_V = np.array([[0.1, 0.3, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.2]])
TRIANGLE_T = np.array([[0, 1, 2]])


def world_vertices(model: ImportedModel) -> list[np.ndarray]:
    return [apply(v.T_world, s.vertices) for link in model.links for v in link.visuals for s in v.surfaces]


def by_name(world: ImportedWorld, name: str) -> ImportedModel:
    return next(m for m in world.models if m.name == name)


def test_nested_poses_place_a_mesh_where_hand_calculation_says(
    tmp_path: Path, obj_writer: Callable[..., None], world_writer: Callable[..., Path]
) -> None:
    obj_writer(tmp_path / "tri.obj", TRIANGLE_V, TRIANGLE_T)
    world = world_writer(
        tmp_path / "w.sdf",
        """<model name="shelf"><pose>2 1 0 0 0 1.5707963267948966</pose>
             <link name="board"><pose>0.5 0 0.3 0 0 0</pose>
               <visual name="v"><pose>0 0 0.1 1.5707963267948966 0 0</pose>
                 <geometry><mesh><uri>tri.obj</uri><scale>2 1 1</scale></mesh></geometry></visual></link></model>""",
    )
    model = read_world(world, [], ProblemLog()).models[0]
    # mesh vertex (0.1, 0.3, 0)
    #   scale (2, 1, 1)                        -> (0.2, 0.3, 0)
    #   visual roll 90° (y -> z, z -> -y)      -> (0.2, 0, 0.3);  + (0, 0, 0.1) -> (0.2, 0, 0.4)
    #   link offset (0.5, 0, 0.3)              -> (0.7, 0, 0.7)
    #   model yaw 90° (x -> y, y -> -x)        -> (0, 0.7, 0.7);  + (2, 1, 0)   -> (2, 1.7, 0.7)
    np.testing.assert_allclose(world_vertices(model)[0][0], [2.0, 1.7, 0.7], atol=1e-9)
    # second vertex (0, 0, 0): visual origin (0, 0, 0.1) -> link (0.5, 0, 0.4) -> world (2, 1.5, 0.4)
    np.testing.assert_allclose(world_vertices(model)[0][1], [2.0, 1.5, 0.4], atol=1e-9)


def test_include_pose_overrides_and_nested_models_compose(
    tmp_path: Path, model_writer: Callable[..., Path], world_writer: Callable[..., Path]
) -> None:
    models = tmp_path / "models"
    model_writer(
        models,
        "crate",
        """<model name="crate"><pose>9 9 9 0 0 0</pose><link name="l">
             <visual name="v"><pose>0.5 0 0.25 0 0 0</pose><geometry><box><size>0.2 0.2 0.5</size></box></geometry>
             </visual></link></model>""",
    )
    world = world_writer(
        tmp_path / "w.sdf",
        """<include><uri>model://crate</uri><name>crate_a</name><pose>1 0 0 0 0 0</pose></include>
           <include><uri>model://crate</uri><name>crate_b</name></include>
           <model name="stack"><pose>4 0 0 0 0 0</pose>
             <include><uri>model://crate</uri><name>inner</name><pose>0 1 0 0 0 3.141592653589793</pose></include>
           </model>""",
    )
    read = read_world(world, [models], ProblemLog())
    centre = np.zeros((1, 3))
    # include pose (1, 0, 0) replaces the model's (9, 9, 9): visual centre (0.5, 0, 0.25) + (1, 0, 0)
    a = by_name(read, "crate_a").links[0].visuals[0]
    np.testing.assert_allclose(apply(a.T_world, centre)[0], [1.5, 0.0, 0.25], atol=1e-9)
    # no include pose: the model's own (9, 9, 9) holds -> (9.5, 9, 9.25)
    b = by_name(read, "crate_b").links[0].visuals[0]
    np.testing.assert_allclose(apply(b.T_world, centre)[0], [9.5, 9.0, 9.25], atol=1e-9)
    # nested: yaw 180° turns (0.5, 0) into (-0.5, 0); + (0, 1) -> (-0.5, 1); + stack (4, 0) -> (3.5, 1, 0.25)
    inner = by_name(read, "stack").models[0]
    assert inner.name == "inner" and inner.uri_name == "crate"
    np.testing.assert_allclose(
        apply(inner.links[0].visuals[0].T_world, centre)[0], [3.5, 1.0, 0.25], atol=1e-9
    )


def test_relative_to_frames_of_sdf_1_7(tmp_path: Path, world_writer: Callable[..., Path]) -> None:
    world = world_writer(
        tmp_path / "w.sdf",
        """<frame name="corner"><pose>1 1 0 0 0 1.5707963267948966</pose></frame>
           <model name="m"><pose relative_to="corner">1 0 0 0 0 0</pose>
             <frame name="f" attached_to="a"><pose>0 0 1 0 0 0</pose></frame>
             <link name="a"><pose>0 0 0.5 0 0 0</pose></link>
             <link name="b"><pose relative_to="f">0 0 0 0 0 0</pose>
               <visual name="v"><geometry><sphere><radius>0.1</radius></sphere></geometry></visual></link>
           </model>""",
    )
    model = read_world(world, [], ProblemLog()).models[0]
    # corner at (1, 1) facing +y: 1 m along its x is world (1, 2, 0); link a 0.5 up; frame f 1 m above a
    np.testing.assert_allclose(model.T_world[:3, 3], [1.0, 2.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(model.links[1].visuals[0].T_world[:3, 3], [1.0, 2.0, 1.5], atol=1e-9)


def test_model_uris_resolve_over_several_search_paths_in_order(
    tmp_path: Path, model_writer: Callable[..., Path], world_writer: Callable[..., Path]
) -> None:
    first, second, env_dir = tmp_path / "first", tmp_path / "second", tmp_path / "env"
    box = '<link name="l"><visual name="v"><geometry><box><size>{s} {s} {s}</size></box></geometry></visual></link>'
    model_writer(first, "table", f'<model name="table">{box.format(s=1)}</model>')
    model_writer(second, "chair", f'<model name="chair">{box.format(s=2)}</model>', sdf_file="chair-1.6.sdf")
    model_writer(second, "table", f'<model name="table">{box.format(s=3)}</model>')
    model_writer(env_dir, "lamp", f'<model name="lamp">{box.format(s=4)}</model>')
    world = world_writer(
        tmp_path / "w.sdf",
        "<include><uri>model://table</uri></include><include><uri>model://chair</uri></include>"
        "<include><uri>model://lamp</uri></include>",
    )
    path = model_search_path([first, second], {"GAZEBO_MODEL_PATH": f"{tmp_path / 'nowhere'}:{env_dir}"})
    assert path == [first, second, tmp_path / "nowhere", env_dir]
    read = read_world(world, path, ProblemLog())
    sizes = {m.name: m.links[0].visuals[0].dims_m[0] for m in read.models}
    # table from the first folder (1 m, not the second folder's 3 m), chair from the second (its
    # model.config names chair-1.6.sdf), lamp from GAZEBO_MODEL_PATH
    assert sizes == {"table": 1.0, "chair": 2.0, "lamp": 4.0}


def test_model_config_prefers_the_highest_supported_version(tmp_path: Path) -> None:
    folder = tmp_path / "m" / "thing"
    folder.mkdir(parents=True)
    (folder / "model.config").write_text(
        '<model><sdf version="1.4">old.sdf</sdf><sdf version="1.6">new.sdf</sdf><sdf version="1.9">future.sdf</sdf></model>'
    )
    for name, size in (("old.sdf", 1), ("new.sdf", 2), ("future.sdf", 3)):
        (folder / name).write_text(
            f'<sdf version="1.6"><model name="thing"><link name="l"><visual name="v"><geometry>'
            f"<box><size>{size} 1 1</size></box></geometry></visual></link></model></sdf>"
        )
    world = tmp_path / "w.sdf"
    world.write_text(
        '<sdf version="1.6"><world name="w"><include><uri>model://thing</uri></include></world></sdf>'
    )
    model = read_world(world, [tmp_path / "m"], ProblemLog()).models[0]
    assert model.links[0].visuals[0].dims_m == (2.0, 1.0, 1.0)


def test_meshes_in_obj_and_stl_with_colours_and_scale(
    tmp_path: Path,
    obj_writer: Callable[..., None],
    stl_writer: Callable[..., None],
    model_writer: Callable[..., Path],
    world_writer: Callable[..., Path],
    box_mesh: tuple[np.ndarray, np.ndarray],
) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    obj_writer(
        model_writer(
            a,
            "sofa",
            """<model name="sofa"><link name="l"><visual name="v">
        <geometry><mesh><uri>model://sofa/meshes/sofa.obj</uri><scale>2 1 0.5</scale></mesh></geometry>
        </visual></link></model>""",
        )
        / "meshes"
        / "sofa.obj",
        *box_mesh,
        kd=(0.1, 0.2, 0.9),
    )
    stl_writer(
        model_writer(
            b,
            "fridge",
            """<model name="fridge"><link name="l"><visual name="v">
        <geometry><mesh><uri>model://fridge/meshes/fridge.stl</uri></mesh></geometry>
        <material><diffuse>1 1 1 1</diffuse></material></visual></link></model>""",
        )
        / "meshes"
        / "fridge.stl",
        *box_mesh,
    )
    world = world_writer(
        tmp_path / "w.sdf",
        "<include><uri>model://sofa</uri></include><include><uri>model://fridge</uri></include>",
    )
    read = read_world(world, [a, b], ProblemLog())
    sofa, fridge = (by_name(read, n).links[0].visuals[0] for n in ("sofa", "fridge"))
    lo, hi = sofa.surfaces[0].vertices.min(axis=0), sofa.surfaces[0].vertices.max(axis=0)
    np.testing.assert_allclose([lo, hi], [[-1.0, -0.5, 0.0], [1.0, 0.5, 0.5]], atol=1e-6)
    assert sofa.surfaces[0].color_rgb == pytest.approx((0.1, 0.2, 0.9))
    assert fridge.primitive == "mesh" and fridge.surfaces[0].color_rgb == (1.0, 1.0, 1.0)
    assert len(fridge.surfaces[0].triangles) == 12


def test_primitives_box_cylinder_sphere_and_stock_material(
    tmp_path: Path, world_writer: Callable[..., Path]
) -> None:
    world = world_writer(
        tmp_path / "w.sdf",
        """<model name="things"><link name="l">
             <visual name="b"><geometry><box><size>1 2 3</size></box></geometry>
               <material><script><uri>file://media/materials/scripts/gazebo.material</uri><name>Gazebo/Red</name></script></material></visual>
             <visual name="c"><geometry><cylinder><radius>0.5</radius><length>2</length></cylinder></geometry></visual>
             <visual name="s"><geometry><sphere><radius>0.25</radius></sphere></geometry></visual>
           </link></model>""",
    )
    visuals = read_world(world, [], ProblemLog()).models[0].links[0].visuals
    assert [v.primitive for v in visuals] == ["box", "cylinder", "sphere"]
    box, cylinder, sphere = (v.surfaces[0].vertices for v in visuals)
    np.testing.assert_allclose([box.min(axis=0), box.max(axis=0)], [[-0.5, -1, -1.5], [0.5, 1, 1.5]])
    np.testing.assert_allclose(cylinder[:, 2].min(), -1.0)
    np.testing.assert_allclose(np.linalg.norm(cylinder[:48, :2], axis=1), 0.5)
    np.testing.assert_allclose(np.linalg.norm(sphere, axis=1), 0.25)
    assert visuals[0].surfaces[0].color_rgb == (1.0, 0.0, 0.0)


def test_ogre_script_material_with_a_texture(
    tmp_path: Path, model_writer: Callable[..., Path], world_writer: Callable[..., Path]
) -> None:
    from PIL import Image

    folder = model_writer(
        tmp_path / "models",
        "rug",
        """<model name="rug"><link name="l"><visual name="v"><geometry><box><size>1 1 0.01</size></box></geometry>
             <material><script><uri>model://rug/materials/scripts</uri><uri>model://rug/materials/textures</uri>
             <name>Rug/Pattern</name></script></material></visual></link></model>""",
    )
    (folder / "materials" / "scripts").mkdir(parents=True)
    (folder / "materials" / "textures").mkdir(parents=True)
    (folder / "materials" / "scripts" / "rug.material").write_text(
        "material Rug/Pattern\n{\n  technique\n  {\n    pass\n    {\n      texture_unit\n      {\n"
        "        texture pattern.png\n      }\n    }\n  }\n}\n"
    )
    pixels = np.zeros((4, 4, 3), np.uint8)
    pixels[:2] = (255, 0, 0)
    pixels[2:] = (0, 0, 255)
    Image.fromarray(pixels).save(folder / "materials" / "textures" / "pattern.png")
    world = world_writer(tmp_path / "w.sdf", "<include><uri>model://rug</uri></include>")
    visual = read_world(world, [tmp_path / "models"], ProblemLog()).models[0].links[0].visuals[0]
    # half red, half blue: the mean colour
    assert visual.surfaces[0].color_rgb == pytest.approx((0.5, 0.0, 0.5))


def test_a_missing_mesh_names_the_file_and_the_element(
    tmp_path: Path, model_writer: Callable[..., Path], world_writer: Callable[..., Path]
) -> None:
    model_writer(
        tmp_path / "m",
        "bed",
        """<model name="bed"><link name="frame"><visual name="body">
        <geometry><mesh><uri>model://bed/meshes/bed.dae</uri></mesh></geometry></visual></link></model>""",
    )
    world = world_writer(tmp_path / "w.sdf", "<include><uri>model://bed</uri></include>")
    with pytest.raises(SceneImportError) as caught:
        read_world(world, [tmp_path / "m"], ProblemLog())
    message = str(caught.value)
    assert str(tmp_path / "m" / "bed" / "model.sdf") in message
    assert "visual[body]/geometry/mesh" in message
    assert "bed.dae" in message and "does not exist" in message and "--keep-going" in message


def test_keep_going_skips_what_fails_and_imports_the_rest(
    tmp_path: Path, model_writer: Callable[..., Path], world_writer: Callable[..., Path]
) -> None:
    world = world_writer(
        tmp_path / "w.sdf",
        """<include><uri>model://nothing_here</uri></include>
           <model name="table"><link name="top"><visual name="v"><geometry><box><size>1 1 0.05</size></box></geometry></visual>
             <visual name="broken"><geometry><mesh><uri>missing.stl</uri></mesh></geometry></visual>
             <visual name="hill"><geometry><heightmap><uri>h.png</uri></heightmap></geometry></visual>
             <wobble/></link></model>
           <actor name="walker"/>""",
    )
    problems = ProblemLog(keep_going=True)
    read = read_world(world, [tmp_path], problems)
    assert [m.name for m in read.models] == ["table"]
    assert [v.element.rsplit("/", 3)[-3] for v in read.models[0].links[0].visuals] == ["visual[v]"]
    messages = [str(p) for p in problems.errors]
    assert len(messages) == 5
    assert any(
        "include[model://nothing_here]" in m and "not found on the model search path" in m for m in messages
    )
    assert any("visual[broken]/geometry/mesh" in m and "missing.stl" in m for m in messages)
    assert any("visual[hill]/geometry/heightmap" in m and "not supported" in m for m in messages)
    assert any("link[top]/wobble" in m and "unknown element <wobble>" in m for m in messages)
    assert any("world[test_world]/actor" in m for m in messages)
    assert all(str(world) in m for m in messages)


def test_an_unknown_element_stops_the_import_by_default(
    tmp_path: Path, world_writer: Callable[..., Path]
) -> None:
    world = world_writer(
        tmp_path / "w.sdf",
        '<model name="m"><link name="l"><visual name="v"><geometry><box><size>1 1 1</size></box></geometry><glow/></visual></link></model>',
    )
    with pytest.raises(
        SceneImportError, match=r"model\[m\]/link\[l\]/visual\[v\]/glow: unknown element <glow>"
    ):
        read_world(world, [], ProblemLog())


def test_elements_without_geometry_are_passed_over(tmp_path: Path, world_writer: Callable[..., Path]) -> None:
    world = world_writer(
        tmp_path / "w.sdf",
        """<physics type="ode"/><light name="sun" type="directional"/><scene/><gui/><plugin name="p" filename="x.so"/>
           <model name="m"><static>true</static><plugin name="q" filename="y.so"/><joint name="j" type="fixed"/>
             <link name="l"><inertial/><collision name="c"/><sensor name="s" type="camera"/>
               <visual name="v"><cast_shadows>false</cast_shadows><geometry><empty/></geometry></visual></link></model>""",
    )
    problems = ProblemLog()
    read = read_world(world, [], problems)
    assert read.models[0].links[0].visuals == () and problems.problems == []


def test_sdf_versions_outside_1_4_to_1_7_only_warn(tmp_path: Path, world_writer: Callable[..., Path]) -> None:
    world = world_writer(tmp_path / "w.sdf", '<model name="m"><link name="l"/></model>', version="1.9")
    problems = ProblemLog()
    read_world(world, [], problems)
    assert [p.severity for p in problems.problems] == ["warning"] and "1.9" in problems.problems[0].message


def test_a_file_that_is_not_sdf_is_rejected(tmp_path: Path) -> None:
    bad = tmp_path / "w.sdf"
    bad.write_text("<robot name='urdf'/>")
    with pytest.raises(ValueError, match="not an SDF file"):
        read_world(bad, [], ProblemLog())
    bad.write_text("<sdf version='1.6'><world")
    with pytest.raises(ValueError, match="cannot read SDF file"):
        read_world(bad, [], ProblemLog())


def test_a_model_file_reads_as_a_world_of_that_model(tmp_path: Path) -> None:
    path = tmp_path / "model.sdf"
    path.write_text(
        '<sdf version="1.6"><model name="chair"><pose>1 2 0 0 0 0.5</pose><link name="l"/></model></sdf>'
    )
    read = read_world(path, [], ProblemLog())
    assert read.models[0].name == "chair"
    assert math.atan2(read.models[0].T_world[1, 0], read.models[0].T_world[0, 0]) == pytest.approx(0.5)

"""Imported models to scene objects, walls and rooms; the scene format keeps the geometry where it was."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.common.scene import MeshData, SceneObject
from sage.scenes.importers.assemble import MAX_PARTS, assemble_world, build_object
from sage.scenes.importers.config import ImportConfig
from sage.scenes.importers.labels import CategoryLabeler, parse_label_overrides
from sage.scenes.importers.sdf import (
    ImportedLink,
    ImportedModel,
    ImportedVisual,
    ImportedWorld,
    PrimitiveKind,
)
from sage.scenes.importers.surfaces import Surface, box_surface, cylinder_surface, sphere_surface
from sage.scenes.importers.transforms import apply, pose_matrix
from sage.services.sim.geometry import part_solid, solid_triangles

RED, BLUE = (0.8, 0.1, 0.1), (0.1, 0.2, 0.8)


def visual(
    primitive: PrimitiveKind, dims: tuple[float, ...], surface: Surface, T: np.ndarray
) -> ImportedVisual:
    return ImportedVisual(f"visual[{primitive}]", T, primitive, dims, (surface,))


def box(
    size: tuple[float, float, float], T: np.ndarray, color: tuple[float, float, float] = RED
) -> ImportedVisual:
    return visual("box", size, box_surface(size, color), T)


def model(
    name: str,
    T: np.ndarray,
    visuals: list[ImportedVisual],
    links: dict[str, list[ImportedVisual]] | None = None,
    models: tuple[ImportedModel, ...] = (),
) -> ImportedModel:
    all_links = [ImportedLink("link", tuple(visuals))] + [
        ImportedLink(k, tuple(v)) for k, v in (links or {}).items()
    ]
    return ImportedModel(name, None, "w.sdf", f"model[{name}]", T, tuple(all_links), models)


def world_points(obj: SceneObject, meshes: dict[str, MeshData]) -> np.ndarray:
    """Every vertex of the object's parts in the map frame, as the simulator's geometry builds them."""
    return np.concatenate([solid_triangles(part_solid(obj, p, meshes))[0] for p in obj.parts])


def test_mesh_parts_keep_every_vertex_where_the_world_put_it() -> None:
    # a tilted mesh (roll 30°, pitch 10°) under a model turned by 40°: the scene's object frame only
    # has a yaw, so the vertices are written in that frame and the part's box is their bounding box
    T_model = pose_matrix(3.0, -1.0, 0.0, 0.0, 0.0, math.radians(40))
    T_visual = T_model @ pose_matrix(0.2, 0.1, 0.8, math.radians(30), math.radians(10), 0.0)
    mesh = sphere_surface(0.3, BLUE)
    obj, meshes = build_object(7, "plant", T_model, [visual("mesh", (1, 1, 1), mesh, T_visual)])
    (part,) = obj.parts
    assert part.shape == "mesh" and part.mesh_file == "meshes/object_0007_00.ply"
    assert obj.pose.yaw_rad == pytest.approx(math.radians(40))
    # the simulator's own geometry (part_solid) puts the vertices back where the SDF poses put them
    vertices, _ = solid_triangles(part_solid(obj, part, meshes))
    np.testing.assert_allclose(vertices, apply(T_visual, mesh.vertices), atol=1e-9)
    # the object's origin is its footprint centre at its lowest point
    lowest = apply(T_visual, mesh.vertices)[:, 2].min()
    assert obj.pose.z_m == pytest.approx(lowest)
    assert obj.color_rgb == BLUE and obj.color_name == "blue"


def test_upright_primitives_stay_exact_and_tilted_ones_become_meshes() -> None:
    T_model = pose_matrix(1.0, 2.0, 0.0, 0.0, 0.0, 0.3)
    turned_box = box((1.0, 0.4, 0.2), T_model @ pose_matrix(0.0, 0.0, 0.5, 0.0, 0.0, math.pi / 2))
    tilted_box = box((0.2, 0.2, 0.2), T_model @ pose_matrix(0.5, 0.0, 0.1, 0.0, 0.0, 0.4))
    cylinder = visual(
        "cylinder", (0.1, 0.6), cylinder_surface(0.1, 0.6, BLUE), T_model @ pose_matrix(-0.5, 0, 0.3)
    )
    lying = visual(
        "cylinder",
        (0.1, 0.6),
        cylinder_surface(0.1, 0.6, BLUE),
        T_model @ pose_matrix(0, 0.5, 0.1, math.pi / 2, 0, 0),
    )
    obj, meshes = build_object(1, "table", T_model, [turned_box, tilted_box, cylinder, lying])
    shapes = sorted(p.shape for p in obj.parts)
    assert shapes == ["box", "cylinder", "mesh", "mesh"]
    b = next(p for p in obj.parts if p.shape == "box")
    # turned by 90° in the object frame: its 1.0 x 0.4 footprint reads 0.4 x 1.0
    assert b.size_m == pytest.approx((0.4, 1.0, 0.2))
    c = next(p for p in obj.parts if p.shape == "cylinder")
    assert c.size_m == pytest.approx((0.2, 0.2, 0.6))
    everything = [apply(v.T_world, v.surfaces[0].vertices) for v in (turned_box, tilted_box, cylinder, lying)]
    expected = np.concatenate(everything)
    got = world_points(obj, meshes)
    # together the parts span what the visuals span in the world; only the cylinders' 24-gons may
    # differ, as the simulator draws them unturned (at most r (1 - cos 7.5°) < 1 mm)
    np.testing.assert_allclose(got.min(axis=0), expected.min(axis=0), atol=1e-3)
    np.testing.assert_allclose(got.max(axis=0), expected.max(axis=0), atol=1e-3)


def test_more_than_64_colours_are_merged_to_the_limit() -> None:
    # 80 small tilted boxes (so none stays a primitive), each of its own colour
    colors = np.random.default_rng(0).random((80, 3))
    visuals = [
        box((0.1, 0.1, 0.1), pose_matrix(k * 0.2, 0, 0.05, 0.1, 0, 0), (float(r), float(g), float(b)))
        for k, (r, g, b) in enumerate(colors)
    ]
    obj, meshes = build_object(1, "shelf", np.eye(4), visuals)
    assert len(obj.parts) == MAX_PARTS and len(meshes) == MAX_PARTS


def test_labels_structure_and_nesting(labeler: CategoryLabeler) -> None:
    wall = box((4.0, 0.2, 2.5), pose_matrix(2.0, 3.0, 1.25))
    building = model(
        "my_house",
        np.eye(4),
        [],
        links={"Wall_1": [wall], "Sign": [box((0.3, 0.3, 0.3), pose_matrix(1, 1, 0.15))]},
    )
    door = model("door", np.eye(4), [box((0.6, 0.05, 1.8), pose_matrix(0.0, 0.35, 0.9))])
    fridge = model("fridge", np.eye(4), [box((0.7, 0.7, 1.8), pose_matrix(0, 0, 0.9))], models=(door,))
    sofa = model("sofa_left", pose_matrix(3, 1, 0), [box((2.0, 0.9, 0.8), pose_matrix(3, 1, 0.4))])
    leg = model("leg_4", np.eye(4), [box((0.05, 0.05, 0.7), pose_matrix(1.5, 1.5, 0.35))])
    lounge = model("lounge_set", np.eye(4), [], models=(sofa, leg))
    robot = model("turtlebot_waffle", np.eye(4), [box((0.3, 0.3, 0.2), pose_matrix(1, 2, 0.1))])
    labeler = CategoryLabeler(
        labeler.categories,
        labeler.encoder,
        labeler.similarity_floor,
        parse_label_overrides({"turtlebot*": "ignore"}, "t"),
    )
    out = assemble_world(
        ImportedWorld("home", "w.sdf", (building, fridge, lounge, robot)), labeler, ImportConfig()
    )
    by_name = {r.name: (r.category, r.method) for r in out.objects}
    # the building's unknown geometry stays an object; its wall link is structure
    assert by_name["model[my_house]"] == ("object", "unknown")
    assert out.structure == ["model[my_house]/link[Wall_1]"]
    assert out.scene.walls and max(w.height_m for w in out.scene.walls) == 2.5
    # a fridge's "door" is part of the fridge, not structure
    assert by_name["model[fridge]"] == ("refrigerator", "table") and "model[door]" not in by_name
    # a nested sofa is its own object; a nested leg of unknown kind joins its parent
    assert by_name["model[sofa_left]"] == ("sofa", "table")
    assert by_name["model[lounge_set]"] == ("object", "unknown")
    assert out.ignored == ["model[turtlebot_waffle]"]
    assert [o.id for o in out.scene.objects] == [1, 2, 3, 4]
    fridge_obj = out.scene.objects[[r.name for r in out.objects].index("model[fridge]")]
    assert len(fridge_obj.parts) == 2


def test_one_room_over_walls_and_objects(labeler: CategoryLabeler) -> None:
    config = ImportConfig()
    table = model("table", np.eye(4), [box((1.0, 1.0, 0.7), pose_matrix(1.0, 1.0, 0.35))])
    open_world = assemble_world(ImportedWorld("open", "w.sdf", (table,)), labeler, config)
    (room,) = open_world.scene.rooms
    # no walls: the objects' bounds grown by open_margin_m (1 m)
    xs, ys = zip(*room.polygon_xy, strict=True)
    assert (min(xs), max(xs), min(ys), max(ys)) == pytest.approx((-0.5, 2.5, -0.5, 2.5))
    assert room.room_type == config.default_room_type
    assert open_world.scene.ceiling is False
    walls = model("walls", np.eye(4), [box((4.0, 0.2, 2.5), pose_matrix(2.0, -1.0, 1.25))])
    ceiling = model("ceiling", np.eye(4), [box((4.0, 4.0, 0.1), pose_matrix(2.0, 1.0, 2.55))])
    closed = assemble_world(ImportedWorld("closed", "w.sdf", (table, walls, ceiling)), labeler, config)
    xs, ys = zip(*closed.scene.rooms[0].polygon_xy, strict=True)
    # with walls: their outer faces and the objects, no margin
    assert (min(xs), max(xs), min(ys), max(ys)) == pytest.approx((0.0, 4.0, -1.1, 1.5))
    assert closed.scene.ceiling is True


def test_an_empty_import_is_an_error(labeler: CategoryLabeler) -> None:
    with pytest.raises(ValueError, match="nothing to make a scene of"):
        assemble_world(ImportedWorld("void", "w.sdf", ()), labeler, ImportConfig())

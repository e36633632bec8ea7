"""Scene model and file format: round trip, validation, clear errors for broken files, mesh parts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import open3d as o3d
import pydantic
import pytest
from scene_helpers import box, room_scene, two_rooms

from sage.common.scene import (
    SCENE_FILE,
    ObjectPose,
    Part,
    Room,
    Scene,
    SceneFormatError,
    SceneObject,
    load_meshes,
    load_scene,
    mesh_files,
    save_scene,
)


def test_save_then_load_gives_the_same_scene(tmp_path: Path) -> None:
    scene = room_scene(objects=[box(1, 2.0, 2.0, (0.5, 0.5, 0.8)), box(2, 4.0, 1.0, (1.0, 0.4, 1.2))])
    path = save_scene(scene, tmp_path / "home")
    assert path == tmp_path / "home" / SCENE_FILE
    assert load_scene(tmp_path / "home") == scene
    assert load_scene(path) == scene
    assert json.loads(path.read_text())["format_version"] == 1


def test_scene_reports_area_bounds_and_categories() -> None:
    scene = room_scene(width=5.0, height=3.0, objects=[box(1, 1, 1, (0.4, 0.4, 0.4), category="plant")])
    assert scene.area_m2 == pytest.approx(15.0)
    (x0, y0), (x1, y1) = scene.bounds_xy()
    assert x0 < 0 < 5 < x1 and y0 < 0 < 3 < y1
    assert scene.categories() == ["plant"]
    assert scene.object_by_id(1).category == "plant"
    with pytest.raises(KeyError, match="no object with id 7"):
        scene.object_by_id(7)


def _write(tmp_path: Path, document: object) -> Path:
    (tmp_path / SCENE_FILE).write_text(json.dumps(document) if not isinstance(document, str) else document)
    return tmp_path


def test_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(SceneFormatError, match="no scene file"):
        load_scene(tmp_path)


def test_broken_json_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(SceneFormatError, match=r"scene\.json is not valid JSON"):
        load_scene(_write(tmp_path, '{"rooms": [}'))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.pop("rooms"), r"rooms: Field required"),
        (lambda d: d.update(format_version=99), r"format_version: .*reads scene format version 1, got 99"),
        (lambda d: d["objects"][0].update(color_rgb=[2.0, 0.0, 0.0]), r"objects\.0\.color_rgb: .*\[0, 1\]"),
        (lambda d: d["objects"][0]["parts"][0].update(size_m=[0.0, 1.0, 1.0]), r"size_m: .*positive"),
        (lambda d: d["objects"][0]["parts"][0].update(shape="sphere"), r"shape"),
        (lambda d: d["objects"].append(dict(d["objects"][0])), r"object ids must be unique, repeated: \[1\]"),
        (lambda d: d["rooms"][0].update(polygon_xy=[[0, 0], [1, 1], [2, 2]]), r"non-zero area"),
        (lambda d: d["rooms"][0].update(room_type="garage"), r"room_type"),
        (lambda d: d.update(surprise=1), r"surprise: Extra inputs are not permitted"),
        (lambda d: d["objects"][0]["pose"].update(x_m="far"), r"pose\.x_m"),
    ],
)
def test_invalid_fields_are_named(tmp_path: Path, edit, message: str) -> None:
    document = json.loads(room_scene(objects=[box(1, 1.0, 1.0, (0.5, 0.5, 0.5))]).model_dump_json())
    edit(document)
    with pytest.raises(SceneFormatError, match=message):
        load_scene(_write(tmp_path, document))


def test_door_must_name_existing_rooms() -> None:
    document = json.loads(two_rooms().model_dump_json())
    document["doors"][0]["room_ids"] = [1, 5]
    with pytest.raises(pydantic.ValidationError, match=r"unknown room ids \[5\]"):
        Scene.model_validate(document)


def test_cylinder_parts_need_a_round_footprint() -> None:
    with pytest.raises(pydantic.ValidationError, match="equal x and y"):
        Part(shape="cylinder", size_m=(0.3, 0.5, 1.0))
    with pytest.raises(pydantic.ValidationError, match="mesh_file must be given"):
        Part(shape="mesh", size_m=(0.3, 0.5, 1.0))


def _mesh_scene(tmp_path: Path, mesh_name: str) -> Scene:
    room = Room(id=1, room_type="office", polygon_xy=[(0, 0), (4, 0), (4, 4), (0, 4)])
    obj = SceneObject(
        id=1,
        category="statue",
        color_rgb=(0.5, 0.5, 0.5),
        pose=ObjectPose(x_m=2.0, y_m=2.0, yaw_rad=0.3),
        parts=[Part(shape="mesh", size_m=(0.4, 0.4, 1.0), mesh_file=mesh_name)],
    )
    return Scene(rooms=[room], objects=[obj])


def test_mesh_parts_load_from_files_next_to_the_scene(tmp_path: Path) -> None:
    mesh = o3d.geometry.TriangleMesh.create_cone(radius=2.0, height=5.0)
    (tmp_path / "meshes").mkdir()
    o3d.io.write_triangle_mesh(tmp_path / "meshes" / "cone.ply", mesh)
    scene = _mesh_scene(tmp_path, "meshes/cone.ply")
    save_scene(scene, tmp_path)
    loaded = load_scene(tmp_path)
    assert mesh_files(loaded) == ["meshes/cone.ply"]
    meshes = load_meshes(loaded, tmp_path)
    assert meshes["meshes/cone.ply"].triangles.shape == (len(mesh.triangles), 3)
    np.testing.assert_allclose(meshes["meshes/cone.ply"].vertices, np.asarray(mesh.vertices))


def test_missing_or_escaping_mesh_files_are_refused(tmp_path: Path) -> None:
    save_scene(_mesh_scene(tmp_path, "nothing.ply"), tmp_path)
    with pytest.raises(SceneFormatError, match=r"'nothing\.ply' named in .* does not exist"):
        load_meshes(load_scene(tmp_path), tmp_path)
    save_scene(_mesh_scene(tmp_path, "../outside.ply"), tmp_path)
    with pytest.raises(SceneFormatError, match="outside the scene directory"):
        load_meshes(load_scene(tmp_path), tmp_path)

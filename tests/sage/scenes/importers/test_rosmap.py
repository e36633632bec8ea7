"""ROS map_server floor plans: thresholds, image orientation, walls, objects, rooms."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sage.scenes.importers.config import ImportConfig
from sage.scenes.importers.files import read_map
from sage.scenes.importers.labels import CategoryLabeler
from sage.scenes.importers.layout import Layout, LayoutObject, layout_objects, parse_layout
from sage.scenes.importers.problems import ProblemLog
from sage.scenes.importers.rosmap import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    MapMetadata,
    map_occupancy,
    map_scene,
    unknown_grey_warning,
)

META = MapMetadata(
    image="m.pgm", resolution=0.1, origin=(-1.0, -2.0, 0.0), occupied_thresh=0.65, free_thresh=0.196
)


def test_thresholds_negate_and_row_order() -> None:
    # image row 0 is the top of the map: black (0) top-left, grey (205) and white (254) below
    image = np.array([[0, 254], [205, 254], [254, 254]], dtype=np.uint8)
    occupancy = map_occupancy(image, None, META)
    # p = (255 - v) / 255: 1.0 occupied, 0.196 unknown (not below 0.196), 0.004 free; rows flipped
    assert occupancy.tolist() == [[FREE, FREE], [UNKNOWN, FREE], [OCCUPIED, FREE]]
    negated = map_occupancy(image, None, META.model_copy(update={"negate": 1}))
    assert negated[2, 0] == FREE and negated[0, 1] == OCCUPIED
    scale = map_occupancy(image, None, META.model_copy(update={"mode": "scale"}))
    assert scale[1, 0] == FREE
    transparent = map_occupancy(image, np.array([[0, 255], [255, 255], [255, 255]], np.uint8), META)
    assert transparent[2, 0] == UNKNOWN


def test_raw_mode_reads_percentages() -> None:
    image = np.array([[100, 0, 50, 255]], dtype=np.uint8)
    assert map_occupancy(image, None, META.model_copy(update={"mode": "raw"})).tolist() == [
        [OCCUPIED, FREE, UNKNOWN, UNKNOWN]
    ]


def test_metadata_is_validated() -> None:
    with pytest.raises(ValueError, match="free_thresh"):
        MapMetadata(image="m.pgm", resolution=0.05, origin=(0, 0, 0), occupied_thresh=0.2, free_thresh=0.5)
    with pytest.raises(ValueError, match="Extra inputs"):
        MapMetadata.model_validate({"image": "m.pgm", "resolution": 0.05, "origin": [0, 0, 0], "colour": 1})
    with pytest.raises(ValueError, match="H x W uint8"):
        map_occupancy(np.zeros((2, 2), np.float32), None, META)


def test_walls_land_on_the_occupied_cells() -> None:
    occupancy = np.zeros((10, 20), dtype=np.int8)
    occupancy[0, :] = OCCUPIED  # bottom row of the grid (last image row)
    occupancy[:, 19] = OCCUPIED
    out = map_scene(occupancy, META, ImportConfig(), "plan")
    assert len(out.scene.walls) == 2
    bottom = next(w for w in out.scene.walls if w.start_xy[1] == w.end_xy[1])
    # cells are 0.1 m from (-1, -2): the bottom row spans y in [-2, -1.9] and x in [-1, 1]; the
    # right column joins it there and runs on above as a wall of its own
    assert bottom.start_xy == pytest.approx((-1.0, -1.95)) and bottom.end_xy == pytest.approx((1.0, -1.95))
    assert bottom.thickness_m == pytest.approx(0.1) and bottom.height_m == 2.5
    (room,) = out.scene.rooms
    np.testing.assert_allclose(room.polygon_xy, [(-1.0, -2.0), (1.0, -2.0), (1.0, -1.0), (-1.0, -1.0)])


def test_unknown_cells_are_solid_unless_asked_otherwise() -> None:
    occupancy = np.full((6, 6), UNKNOWN, dtype=np.int8)
    occupancy[1:5, 1:5] = FREE
    solid = map_scene(occupancy, META, ImportConfig(), "plan")
    free = map_scene(occupancy, META, ImportConfig(unknown_cells="free"), "plan")
    assert len(solid.scene.walls) == 4 and free.scene.walls == []


def test_a_turned_map_turns_its_walls_and_room() -> None:
    occupancy = np.zeros((2, 4), dtype=np.int8)
    occupancy[0, :] = OCCUPIED
    meta = META.model_copy(update={"origin": (1.0, 1.0, math.pi / 2)})
    out = map_scene(occupancy, meta, ImportConfig(), "plan")
    (wall,) = out.scene.walls
    # along the map's x axis, which points along world +y: from (1 - 0.05, 1) to (1 - 0.05, 1.4)
    assert wall.start_xy == pytest.approx((0.95, 1.0)) and wall.end_xy == pytest.approx((0.95, 1.4))


def test_layout_objects_and_categories(labeler: CategoryLabeler) -> None:
    layout = parse_layout(
        [
            {
                "category": "bed",
                "x": 1,
                "y": 2,
                "yaw": 0.5,
                "size": [1.6, 2.0, 0.5],
                "color": [0.9, 0.9, 0.9],
            },
            {"category": "couch", "x": 3, "y": 2},
            {"category": "robot arm", "x": 0, "y": 0, "size": [0.3, 0.3, 1.0]},
            {"category": "gizmo", "x": 0, "y": 1},
        ],
        "objects.json",
    )
    problems = ProblemLog(keep_going=True)
    placed = layout_objects(layout, labeler, problems, "objects.json")
    bed, couch, arm = (o for o, _ in placed)
    assert bed.parts[0].size_m == (1.6, 2.0, 0.5) and bed.pose.yaw_rad == 0.5 and bed.color_name == "white"
    # "couch" is a sofa by the word table, with the sofa's typical size and colour
    assert couch.category == "sofa" and couch.parts[0].size_m == pytest.approx((2.0, 0.9, 0.85))
    # a category the simulator does not know is kept as written (a warning says so)
    assert arm.category == "robot arm"
    assert [p.severity for p in problems.problems] == ["warning", "warning", "error"]
    assert "gizmo" in str(problems.errors[0]) and "give 'size'" in str(problems.errors[0])
    assert [r.method for _, r in placed] == ["given", "table", "kept"]


@pytest.mark.parametrize(
    ("document", "message"),
    [
        ([{"category": "bed", "x": 1}], r"objects\.0\.y: Field required"),
        ([{"category": "bed", "x": 1, "y": 1, "size": [1, 0, 1]}], "all positive"),
        ([{"category": "bed", "x": 1, "y": 1, "color": [200, 10, 10]}], r"in \[0, 1\]"),
        ({"rooms": [{"room_type": "garage", "polygon": [[0, 0], [1, 0], [1, 1]]}]}, "room_type"),
        ({"objects": [], "extra": 1}, "Extra inputs"),
    ],
)
def test_bad_layouts_name_the_field(document: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_layout(document, "objects.json")


def test_read_map_from_yaml_and_pgm(tmp_path: Path) -> None:
    from PIL import Image

    pixels = np.full((3, 4), 254, dtype=np.uint8)
    pixels[0, 0] = 0
    Image.fromarray(pixels, mode="L").save(tmp_path / "plan.pgm")
    (tmp_path / "plan.yaml").write_text(
        "image: plan.pgm\nresolution: 0.05\norigin: [-1.0, -2.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n"
    )
    meta, value, alpha = read_map(tmp_path / "plan.yaml")
    assert meta.resolution == 0.05 and alpha is None
    occupancy = map_occupancy(value, alpha, meta)
    # the black pixel at the image's top-left is the grid's top row (largest y), first column
    assert occupancy[2, 0] == OCCUPIED and occupancy.sum() == OCCUPIED
    (tmp_path / "bad.yaml").write_text("image: nothere.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(ValueError, match="cannot read map image"):
        read_map(tmp_path / "bad.yaml")


def test_layout_defaults() -> None:
    assert Layout().objects == [] and LayoutObject(category="bed", x=0, y=0).size is None


def test_unknown_cells_may_stay_unknown_neither_wall_nor_floor() -> None:
    from sage.services.sim.config import BaseConfig, GroundTruthConfig
    from sage.services.sim.ground_truth import GroundTruth

    occupancy = np.full((10, 12), UNKNOWN, dtype=np.int8)
    occupancy[2:8, 2:9] = FREE
    occupancy[2:8, 9] = OCCUPIED
    out = map_scene(occupancy, META, ImportConfig(unknown_cells="unknown"), "plan")
    assert len(out.scene.walls) == 1
    # the floor is the free cells' rectangle: (2, 8) x (2, 9) cells of 0.1 m from (-1, -2)
    (room,) = out.scene.rooms
    np.testing.assert_allclose(room.polygon_xy, [(-0.8, -1.8), (-0.1, -1.8), (-0.1, -1.2), (-0.8, -1.2)])
    truth = GroundTruth(out.scene, GroundTruthConfig(resolution_m=0.05), BaseConfig(radius_m=0.05))
    assert not truth.collides(-0.45, -1.5)  # inside the free cells
    assert truth.collides(-0.9, -1.9)  # an unknown cell: no wall there, but no floor either


@pytest.mark.parametrize(
    ("yaml_thresholds", "key", "reading"),
    [
        ({"free_thresh": 0.25}, "free_thresh", "free_thresh 0.25 reads as free (p = 0.196 < 0.25)"),
        ({"negate": 1}, "occupied_thresh", "occupied_thresh 0.65 reads as occupied (p = 0.804 > 0.65)"),
        ({"mode": "scale"}, "mode", "scale mode reads as free"),
    ],
)
def test_thresholds_that_swallow_the_unknown_grey_are_warned_about(
    yaml_thresholds: dict[str, object], key: str, reading: str
) -> None:
    value = np.full((20, 10), 254, dtype=np.uint8)
    value[:, 5:] = 205  # map_saver's unknown grey: 100 of 200 pixels, 1 m² at 0.1 m
    meta = META.model_copy(update=yaml_thresholds)
    warning = unknown_grey_warning(value, None, meta)
    assert warning is not None
    assert warning[0] == key
    assert warning[1].startswith("100 pixels (1.0 m²) hold map_saver's unknown grey 205, which " + reading)
    assert unknown_grey_warning(value, None, META) is None  # the defaults read it as unknown
    value[:, 5:] = 254
    assert unknown_grey_warning(value, None, meta) is None  # no grey, nothing to warn about


def test_the_import_reports_the_swallowed_grey(tmp_path: Path, labeler: CategoryLabeler) -> None:
    from PIL import Image

    from sage.scenes.importers.pipelines import import_map

    pixels = np.full((40, 40), 205, dtype=np.uint8)
    pixels[10:30, 10:30] = 254
    Image.fromarray(pixels, mode="L").save(tmp_path / "flat.pgm")
    (tmp_path / "flat.yaml").write_text(
        "image: flat.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nfree_thresh: 0.25\noccupied_thresh: 0.65\n"
    )
    (problem,) = import_map(tmp_path / "flat.yaml", ImportConfig(), labeler).report.problems
    assert (problem.severity, problem.element) == ("warning", "free_thresh")
    assert problem.message.startswith("1200 pixels (3.0 m²) hold map_saver's unknown grey 205")

"""The Collada corpus: small files in the styles common exporters write, each with a known answer.

The files in ``collada_corpus/`` are written by hand after the exporters' output (each file's
comment says which exporter, which of its habits it carries, and its expected triangle count and
bounds): Blender (polylists, baked matrices, light and camera nodes), SketchUp (inches, components
in ``<library_nodes>`` placed with ``<instance_node>``, edges as ``<lines>``), 3ds Max through an
FBX-to-Collada converter (centimetres, a ``<node>`` with the id of its ``<visual_scene>``, transform
stacks, ``<polygons>``), Assimp (Y_UP, shared-offset inputs). trimesh 4.12.2 with pycollada 0.9.3
reads the same triangles but ignores ``<unit meter>`` (SketchUp's file comes out 30 x 10 x 10, in
inches), so this reader stays.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from sage.scenes.importers.collada import ColladaError, parse_collada
from sage.scenes.importers.config import ImportConfig
from sage.scenes.importers.labels import CategoryLabeler
from sage.scenes.importers.meshes import MeshLoader, MeshReadError
from sage.scenes.importers.pipelines import import_sdf
from sage.scenes.importers.problems import ProblemLog, SceneImportError

CORPUS = Path(__file__).parent / "collada_corpus"

EXPECTED = {
    "blender_cube.dae": (12, (1.5, -0.5, 0.0), (2.5, 0.5, 1.0), "Z_UP"),
    "sketchup_blocks.dae": (24, (0.0, 0.0, 0.0), (0.762, 0.254, 0.254), "Z_UP"),
    "max_fbx_shared_id.dae": (12, (0.0, 0.5, 0.0), (1.0, 1.5, 0.8), "Z_UP"),
    "assimp_chair.dae": (12, (0.75, 0.0, -0.2), (1.25, 0.9, 0.2), "Y_UP"),
}


def test_the_corpus_is_complete() -> None:
    assert sorted(p.name for p in CORPUS.glob("*.dae")) == sorted(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_each_exporters_file_reads_to_its_known_triangles_and_bounds(name: str) -> None:
    triangles, lo, hi, up_axis = EXPECTED[name]
    doc = parse_collada((CORPUS / name).read_bytes())
    assert doc.triangle_count == triangles
    found_lo, found_hi = doc.bounds()
    np.testing.assert_allclose(found_lo, lo, atol=1e-9)
    np.testing.assert_allclose(found_hi, hi, atol=1e-9)
    assert doc.up_axis == up_axis
    assert doc.skipped == []


def test_the_up_axis_turns_the_geometry_only_when_asked() -> None:
    doc = parse_collada((CORPUS / "assimp_chair.dae").read_bytes(), apply_up_axis=True)
    lo, hi = doc.bounds()
    # Y_UP to Z_UP: (x, y, z) -> (x, -z, y): the 0.9 m height ends up along z
    np.testing.assert_allclose(lo, (0.75, -0.2, 0.0), atol=1e-9)
    np.testing.assert_allclose(hi, (1.25, 0.2, 0.9), atol=1e-9)
    # the winding stays outward: a proper rotation keeps the triangles' order
    assert (
        doc.pieces[0].triangles.tolist()
        == parse_collada((CORPUS / "assimp_chair.dae").read_bytes()).pieces[0].triangles.tolist()
    )


def test_the_shared_id_pattern_imports_without_keep_going(
    tmp_path: Path,
    model_writer: Callable[..., Path],
    world_writer: Callable[..., Path],
    labeler: CategoryLabeler,
) -> None:
    folder = model_writer(
        tmp_path / "models",
        "oak_table",
        """<model name="oak_table"><static>true</static><link name="body"><visual name="v">
        <geometry><mesh><uri>model://oak_table/meshes/table.dae</uri></mesh></geometry></visual></link></model>""",
    )
    (folder / "meshes").mkdir()
    (folder / "meshes" / "table.dae").write_bytes((CORPUS / "max_fbx_shared_id.dae").read_bytes())
    world = world_writer(tmp_path / "w.world", "<include><uri>model://oak_table</uri></include>")
    result = import_sdf(world, [tmp_path / "models"], ImportConfig(), labeler)
    assert result.report.problems == []
    (entry,) = result.report.objects
    assert entry.category == "table"
    (obj,) = result.assembled.scene.objects
    # the object frame sits at the centre of the footprint: the box spans (0, 0.5) .. (1, 1.5) m
    assert (obj.pose.x_m, obj.pose.y_m) == pytest.approx((0.5, 1.0), abs=1e-6)
    assert obj.color_name == "brown"


def test_a_bad_number_names_the_file_the_element_and_its_line(
    tmp_path: Path, model_writer: Callable[..., Path], world_writer: Callable[..., Path]
) -> None:
    text = (CORPUS / "blender_cube.dae").read_text().replace("-1 -1 1 -1 1 -1", "-1 -1 1,5 -1 1 -1")
    folder = model_writer(
        tmp_path / "models",
        "cube",
        """<model name="cube"><link name="l"><visual name="v">
        <geometry><mesh><uri>model://cube/cube.dae</uri></mesh></geometry></visual></link></model>""",
    )
    (folder / "cube.dae").write_text(text)
    line = next(k for k, row in enumerate(text.splitlines(), 1) if "1,5" in row)
    with pytest.raises(MeshReadError) as caught:
        MeshLoader(ProblemLog()).load(folder / "cube.dae")
    message = str(caught.value)
    assert str(folder / "cube.dae") in message
    assert "library_geometries/geometry[Cube-mesh]/mesh/source[Cube-mesh-positions]/float_array" in message
    assert f"(line {line}, column 11)" in message and "'1,5'" in message
    world = world_writer(tmp_path / "w.world", "<include><uri>model://cube</uri></include>")
    from sage.scenes.importers.sdf import read_world

    with pytest.raises(SceneImportError) as imported:
        read_world(world, [tmp_path / "models"], ProblemLog())
    assert "visual[v]/geometry/mesh" in str(imported.value) and f"line {line}" in str(imported.value)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (('url="#Scene"/></scene>', 'url="#Cube"/></scene>'), "names no <visual_scene>"),
        (("<vcount>4 4 4 4 4 4 </vcount>", "<vcount>4 4 4 4 4 9 </vcount>"), "fewer indices than"),
        (("<up_axis>Z_UP</up_axis>", "<up_axis>W_UP</up_axis>"), "must be X_UP, Y_UP or Z_UP"),
        (('<matrix sid="transform">0.5 0 0 2', '<matrix sid="transform">0.5 0 0'), "needs 16 finite"),
    ],
)
def test_spec_violations_are_refused_with_the_element(edit: tuple[str, str], message: str) -> None:
    text = (CORPUS / "blender_cube.dae").read_text()
    assert edit[0] in text
    with pytest.raises(ColladaError, match=message) as caught:
        parse_collada(text.replace(*edit))
    assert "(line " in str(caught.value)

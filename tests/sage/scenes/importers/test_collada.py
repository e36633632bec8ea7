"""The minimal Collada reader: units, node transforms, primitives, effect colours and textures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sage.scenes.importers.collada import ColladaError, parse_collada
from sage.scenes.importers.meshes import MeshLoader, MeshReadError
from sage.scenes.importers.problems import ProblemLog

DAE = """<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="centimeter" meter="0.01"/><up_axis>Z_UP</up_axis></asset>
  <library_images><image id="img"><init_from>tex.png</init_from></image></library_images>
  <library_effects>
    <effect id="green-fx"><profile_COMMON><technique sid="t"><lambert>
      <diffuse><color>0 1 0 1</color></diffuse></lambert></technique></profile_COMMON></effect>
    <effect id="tex-fx"><profile_COMMON>
      <newparam sid="surf"><surface type="2D"><init_from>img</init_from></surface></newparam>
      <newparam sid="samp"><sampler2D><source>surf</source></sampler2D></newparam>
      <technique sid="t"><phong><diffuse><texture texture="samp" texcoord="UV"/></diffuse></phong></technique>
    </profile_COMMON></effect>
  </library_effects>
  <library_materials>
    <material id="green"><instance_effect url="#green-fx"/></material>
    <material id="textured"><instance_effect url="#tex-fx"/></material>
  </library_materials>
  <library_geometries>
    <geometry id="quad" name="Quad"><mesh>
      <source id="quad-pos"><float_array id="qa" count="12">0 0 0 100 0 0 100 100 0 0 100 0</float_array>
        <technique_common><accessor source="#qa" count="4" stride="3"/></technique_common></source>
      <source id="quad-n"><float_array id="qn" count="3">0 0 1</float_array>
        <technique_common><accessor source="#qn" count="1" stride="3"/></technique_common></source>
      <vertices id="quad-v"><input semantic="POSITION" source="#quad-pos"/></vertices>
      <polylist material="mat" count="1"><input semantic="VERTEX" source="#quad-v" offset="0"/>
        <input semantic="NORMAL" source="#quad-n" offset="1"/><vcount>4</vcount><p>0 0 1 0 2 0 3 0</p></polylist>
      <lines count="1"><input semantic="VERTEX" source="#quad-v" offset="0"/><p>0 1</p></lines>
    </mesh></geometry>
    <geometry id="tri" name="Tri"><mesh>
      <source id="tri-pos"><float_array id="ta" count="9">0 0 0 50 0 0 0 0 50</float_array>
        <technique_common><accessor source="#ta" count="3" stride="3"/></technique_common></source>
      <vertices id="tri-v"><input semantic="POSITION" source="#tri-pos"/></vertices>
      <triangles material="mat" count="1"><input semantic="VERTEX" source="#tri-v" offset="0"/><p>0 1 2</p></triangles>
    </mesh></geometry>
  </library_geometries>
  <library_nodes><node id="shared" name="Shared"><translate>0 0 10</translate>
    <instance_geometry url="#tri"><bind_material><technique_common>
      <instance_material symbol="mat" target="#textured"/></technique_common></bind_material></instance_geometry>
  </node></library_nodes>
  <library_visual_scenes><visual_scene id="scene">
    <node id="top" name="Top"><translate>100 0 0</translate><rotate>0 0 1 90</rotate>
      <instance_geometry url="#quad"><bind_material><technique_common>
        <instance_material symbol="mat" target="#green"/></technique_common></bind_material></instance_geometry>
      <node id="child" name="Child"><scale>2 2 2</scale><instance_node url="#shared"/></node>
    </node>
  </visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#scene"/></scene>
</COLLADA>
"""


def test_units_node_transforms_and_polylists() -> None:
    doc = parse_collada(DAE)
    quad, tri = doc.pieces
    # quad corner (100, 0, 0) cm: rotate 90° about z -> (0, 100, 0); translate (100, 0, 0) -> (100, 100, 0) cm
    np.testing.assert_allclose(quad.vertices[1], [1.0, 1.0, 0.0], atol=1e-12)
    assert quad.triangles.tolist() == [[0, 1, 2], [0, 2, 3]]
    assert quad.color_rgb == (0.0, 1.0, 0.0) and quad.texture is None
    assert "Top" in quad.names and "Quad" in quad.names
    # tri corner (50, 0, 0): translate (0, 0, 10) -> (50, 0, 10); scale 2 -> (100, 0, 20);
    # rotate 90° -> (0, 100, 20); translate (100, 0, 0) -> (100, 100, 20) cm
    np.testing.assert_allclose(tri.vertices[1], [1.0, 1.0, 0.2], atol=1e-12)
    assert tri.texture == "tex.png" and tri.color_rgb is None
    assert doc.skipped == []


def test_texture_mean_colour_through_the_mesh_loader(tmp_path: Path) -> None:
    from PIL import Image

    (tmp_path / "thing.dae").write_text(DAE)
    Image.new("RGB", (8, 8), (204, 102, 51)).save(tmp_path / "tex.png")
    surfaces = MeshLoader(ProblemLog()).load(tmp_path / "thing.dae")
    assert surfaces[0].color_rgb == (0.0, 1.0, 0.0)
    assert surfaces[1].color_rgb == pytest.approx((0.8, 0.4, 0.2))


def test_a_missing_texture_is_a_warning_and_grey(tmp_path: Path) -> None:
    (tmp_path / "thing.dae").write_text(DAE)
    problems = ProblemLog()
    surfaces = MeshLoader(problems).load(tmp_path / "thing.dae")
    assert surfaces[1].color_rgb == (0.7, 0.7, 0.7)
    assert [p.severity for p in problems.problems] == ["warning"] and "tex.png" in problems.problems[
        0
    ].element


def test_submesh_selection_and_centering(tmp_path: Path) -> None:
    (tmp_path / "thing.dae").write_text(DAE)
    loader = MeshLoader(ProblemLog())
    (quad,) = loader.load(tmp_path / "thing.dae", submesh="Quad", center=True)
    # the quad spans x, y in [0, 1] m after its node transform; centred, it spans [-0.5, 0.5]
    np.testing.assert_allclose(
        [quad.vertices.min(axis=0), quad.vertices.max(axis=0)], [[-0.5, -0.5, 0], [0.5, 0.5, 0]], atol=1e-12
    )
    with pytest.raises(MeshReadError, match="no submesh named 'Nope'"):
        loader.load(tmp_path / "thing.dae", submesh="Nope")


def test_trifans_tristrips_and_polygons() -> None:
    body = """<source id="p"><float_array id="a" count="15">0 0 0 1 0 0 1 1 0 0 1 0 0.5 2 0</float_array>
        <technique_common><accessor source="#a" count="5" stride="3"/></technique_common></source>
        <vertices id="v"><input semantic="POSITION" source="#p"/></vertices>
        <trifans count="1"><input semantic="VERTEX" source="#v" offset="0"/><p>0 1 2 3</p></trifans>
        <tristrips count="1"><input semantic="VERTEX" source="#v" offset="0"/><p>0 1 3 2</p></tristrips>
        <polygons count="1"><input semantic="VERTEX" source="#v" offset="0"/><p>3 2 4</p></polygons>"""
    doc = parse_collada(
        f'<COLLADA><library_geometries><geometry id="g"><mesh>{body}</mesh></geometry></library_geometries></COLLADA>'
    )
    fan, strip, polygon = doc.pieces
    assert len(fan.triangles) == 2 and len(strip.triangles) == 2 and len(polygon.triangles) == 1
    # without a visual scene every geometry is read where it is
    np.testing.assert_allclose(polygon.vertices.max(axis=0), [1.0, 2.0, 0.0])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("<COLLADA><asset>", "not well-formed"),
        ("<mesh/>", "not <COLLADA>"),
        (
            '<COLLADA><library_geometries><geometry id="g"><mesh><triangles><input semantic="VERTEX" source="#nope" offset="0"/>'
            "<p>0 1 2</p></triangles></mesh></geometry></library_geometries></COLLADA>",
            r"<library_geometries/geometry\[g\]/mesh/triangles/input> \(line 1, column 64\): names a position "
            "source '#nope' that this <mesh> lacks",
        ),
    ],
)
def test_broken_documents_are_rejected_with_a_reason(text: str, message: str) -> None:
    with pytest.raises(ColladaError, match=message):
        parse_collada(text)


def test_unsupported_parts_are_listed_not_silently_dropped() -> None:
    doc = parse_collada(
        '<COLLADA><library_visual_scenes><visual_scene id="s"><node name="rig"><lookat>0 0 0 1 0 0 0 0 1</lookat>'
        '<instance_controller url="#skin"/></node></visual_scene></library_visual_scenes></COLLADA>'
    )
    assert doc.pieces == []
    assert any("lookat" in s for s in doc.skipped) and any("instance_controller" in s for s in doc.skipped)


def test_obj_textures_count_by_their_mean_colour(tmp_path: Path) -> None:
    from PIL import Image

    Image.new("RGB", (4, 4), (10, 200, 30)).save(tmp_path / "tex.png")
    (tmp_path / "t.mtl").write_text("newmtl m\nKd 1 1 1\nmap_Kd tex.png\n")
    (tmp_path / "t.obj").write_text(
        "mtllib t.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl m\nf 1/1 2/2 3/3\n"
    )
    (surface,) = MeshLoader(ProblemLog()).load(tmp_path / "t.obj")
    assert surface.color_rgb == pytest.approx((10 / 255, 200 / 255, 30 / 255))
    with pytest.raises(MeshReadError, match=r"supported: \.dae"):
        MeshLoader(ProblemLog()).load(tmp_path / "tex.png")

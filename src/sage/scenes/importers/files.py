"""File access of the importers: label and layout files, map images, and writing the scene out.

A written scene is the generator's format: ``scene.json``, its mesh parts as binary PLY files under
``meshes/`` (read back by :func:`~sage.common.scene.load_meshes`), plus ``import_report.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

from sage.common.scene import save_scene
from sage.scenes.importers.assemble import AssembledScene
from sage.scenes.importers.labels import LabelOverride, parse_label_overrides
from sage.scenes.importers.layout import Layout, parse_layout
from sage.scenes.importers.report import ImportReport
from sage.scenes.importers.rosmap import MapMetadata

REPORT_FILE = "import_report.json"


def read_document(path: Path) -> object:
    """A YAML (``.yaml``, ``.yml``) or JSON file, parsed; ValueError naming the file if it cannot be."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"cannot read {path}: {exc}") from exc
    try:
        if path.suffix.lower() in (".yaml", ".yml"):
            return yaml.safe_load(text)
        return json.loads(text)
    except (yaml.YAMLError, json.JSONDecodeError) as exc:
        raise ValueError(
            f"{path} is not valid {'YAML' if path.suffix.lower() in ('.yaml', '.yml') else 'JSON'}: {exc}"
        ) from exc


def read_label_overrides(path: Path) -> list[LabelOverride]:
    return parse_label_overrides(read_document(path), str(path))


def read_layout(path: Path) -> Layout:
    return parse_layout(read_document(path), str(path))


def read_map(path: Path) -> tuple[MapMetadata, np.ndarray, np.ndarray | None]:
    """A map_server YAML and its image: the metadata, the mean colour per pixel, the alpha channel."""
    from PIL import Image

    document = read_document(path)
    try:
        meta = MapMetadata.model_validate(document)
    except ValueError as exc:
        raise ValueError(f"{path} is not a valid map_server YAML: {exc}") from exc
    image_path = Path(meta.image)
    image_path = image_path if image_path.is_absolute() else path.parent / image_path
    try:
        with Image.open(image_path) as image:
            bands = image.getbands()
            if image.mode not in ("1", "L", "LA", "P", "PA", "RGB", "RGBA"):
                raise ValueError(
                    f"map image {image_path} has pixel mode {image.mode}; 8-bit grey or colour is needed"
                )
            rgba = np.asarray(image.convert("RGBA"), dtype=np.uint8)
            has_alpha = "A" in bands or "transparency" in image.info
    except OSError as exc:
        raise ValueError(f"cannot read map image {image_path} named in {path}: {exc}") from exc
    value = np.rint(rgba[..., :3].astype(np.float64).mean(axis=2)).astype(np.uint8)
    return meta, value, rgba[..., 3].copy() if has_alpha else None


def write_scene(assembled: AssembledScene, report: ImportReport, out: Path) -> Path:
    """Write ``scene.json``, its meshes and the report into ``out``; returns the scene file's path."""
    import open3d as o3d

    out.mkdir(parents=True, exist_ok=True)
    for name, data in assembled.meshes.items():
        file = out / name
        file.parent.mkdir(parents=True, exist_ok=True)
        mesh = o3d.geometry.TriangleMesh(
            o3d.utility.Vector3dVector(data.vertices),
            o3d.utility.Vector3iVector(data.triangles.astype(np.int32)),
        )
        if not o3d.io.write_triangle_mesh(file, mesh, write_ascii=False):
            raise OSError(f"cannot write mesh {file}")
    scene_file = save_scene(assembled.scene, out)
    (out / REPORT_FILE).write_text(report.model_dump_json(indent=1) + "\n", encoding="utf-8")
    return scene_file

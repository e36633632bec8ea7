"""Diffuse colours of imported visuals: SDF materials, Gazebo's stock material names, OGRE material
scripts, and the mean colour of textures.

Every part of a scene has one colour, so a texture counts by its alpha-weighted mean colour. Gazebo's
stock materials (``Gazebo/Wood`` and friends, defined in Gazebo's own ``gazebo.material``, which is
not installed here) are listed by their diffuse colour; the textured ones by their look, roughly.
"""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sage.scenes.categories import COLORS
from sage.scenes.importers.surfaces import Rgb

log = logging.getLogger(__name__)

DEFAULT_COLOR_RGB: Rgb = (0.7, 0.7, 0.7)
"""What Gazebo shows for a visual without any material: light grey."""

GAZEBO_MATERIALS: dict[str, Rgb] = {
    "Gazebo/Grey": (0.7, 0.7, 0.7),
    "Gazebo/Gray": (0.7, 0.7, 0.7),
    "Gazebo/DarkGrey": (0.175, 0.175, 0.175),
    "Gazebo/White": (1.0, 1.0, 1.0),
    "Gazebo/FlatBlack": (0.1, 0.1, 0.1),
    "Gazebo/Black": (0.0, 0.0, 0.0),
    "Gazebo/Red": (1.0, 0.0, 0.0),
    "Gazebo/RedBright": (0.87, 0.26, 0.07),
    "Gazebo/Green": (0.0, 1.0, 0.0),
    "Gazebo/Blue": (0.0, 0.0, 1.0),
    "Gazebo/SkyBlue": (0.13, 0.74, 1.0),
    "Gazebo/Yellow": (1.0, 1.0, 0.0),
    "Gazebo/ZincYellow": (0.97, 0.95, 0.21),
    "Gazebo/DarkYellow": (0.7, 0.7, 0.0),
    "Gazebo/Purple": (1.0, 0.0, 1.0),
    "Gazebo/Turquoise": (0.0, 1.0, 1.0),
    "Gazebo/Orange": (1.0, 0.51, 0.05),
    "Gazebo/Indigo": (0.33, 0.0, 0.5),
    "Gazebo/Gold": (0.8, 0.64, 0.0),
    "Gazebo/Wood": (0.6, 0.45, 0.3),
    "Gazebo/WoodFloor": (0.55, 0.4, 0.25),
    "Gazebo/WoodPallet": (0.7, 0.55, 0.35),
    "Gazebo/Bricks": (0.6, 0.33, 0.25),
    "Gazebo/CeilingTiled": (0.85, 0.85, 0.85),
    "Gazebo/Residential": (0.75, 0.7, 0.62),
    "Gazebo/Road": (0.25, 0.25, 0.25),
}


@dataclass(frozen=True)
class ScriptMaterial:
    """What an OGRE material script says about a material: its diffuse colour and texture file."""

    diffuse_rgb: Rgb | None
    texture: str | None


def parse_color(text: str | None) -> Rgb | None:
    """An SDF or Collada colour (``r g b [a]``, each in [0, 1]) or None if absent or malformed."""
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        return None
    if len(values) not in (3, 4) or not all(math.isfinite(v) for v in values):
        return None
    r, g, b = (min(max(v, 0.0), 1.0) for v in values[:3])
    return (r, g, b)


def image_mean_color(pixels: np.ndarray) -> Rgb:
    """Alpha-weighted mean colour of an RGBA uint8 image (H x W x 4)."""
    if pixels.ndim != 3 or pixels.shape[2] != 4 or pixels.dtype != np.uint8:
        raise ValueError(f"expected an H x W x 4 uint8 image, got {pixels.dtype} {pixels.shape}")
    rgb = pixels[..., :3].reshape(-1, 3).astype(np.float64) / 255.0
    alpha = pixels[..., 3].reshape(-1).astype(np.float64)
    weights = alpha if alpha.sum() > 0 else np.ones_like(alpha)
    mean = (rgb * weights[:, None]).sum(axis=0) / weights.sum()
    return (float(mean[0]), float(mean[1]), float(mean[2]))


def read_texture_color(path: Path) -> Rgb:
    """Mean colour of an image file (read with Pillow, reduced to at most 128 px a side first)."""
    from PIL import Image

    with Image.open(path) as image:
        image.thumbnail((128, 128))
        pixels = np.asarray(image.convert("RGBA"), dtype=np.uint8)
    return image_mean_color(pixels)


def nearest_color_name(rgb: Rgb) -> str:
    """The simulator's colour name (:data:`~sage.scenes.categories.COLORS`) closest in RGB."""
    target = np.asarray(rgb)
    return min(COLORS, key=lambda name: float(np.sum((np.asarray(COLORS[name]) - target) ** 2)))


_MATERIAL_HEADER = re.compile(r"^\s*material\s+(\S+)")


def parse_ogre_material(text: str, name: str) -> ScriptMaterial | None:
    """The first ``diffuse`` and ``texture`` lines of material ``name`` in an OGRE script, if defined."""
    lines = text.splitlines()
    for start, line in enumerate(lines):
        match = _MATERIAL_HEADER.match(line)
        if match is None or match.group(1).strip('"') != name:
            continue
        depth, seen_brace = 0, False
        diffuse: Rgb | None = None
        texture: str | None = None
        for body in lines[start:]:
            code = body.split("//", 1)[0]
            words = code.split()
            if words and words[0] == "diffuse" and diffuse is None:
                diffuse = parse_color(" ".join(words[1:4]))
            elif words and words[0] == "texture" and texture is None and len(words) > 1:
                texture = words[1]
            depth += code.count("{") - code.count("}")
            seen_brace = seen_brace or "{" in code
            if seen_brace and depth <= 0:
                break
        return ScriptMaterial(diffuse, texture)
    return None


def find_script_material(directories: Iterable[Path], name: str) -> tuple[ScriptMaterial, Path] | None:
    """Look for material ``name`` in the ``.material`` files of the given script folders (or files).

    Returns the material and the folder its script lies in (textures are looked up from there).
    """
    for directory in directories:
        files = [directory] if directory.is_file() else sorted(directory.glob("*.material"))
        for file in files:
            try:
                text = file.read_text(encoding="utf-8", errors="replace")
            except OSError as exc:
                log.warning("cannot read material script %s: %s", file, exc)
                continue
            material = parse_ogre_material(text, name)
            if material is not None:
                return material, file.parent
    return None

"""SDF XML at the level of single elements: files, versions, number lists, elements left unread.

Every part of the reader (models, includes, visuals) parses files, checks versions and reports an
element it does not read; doing it here keeps one wording for each of those errors.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

from sage.scenes.importers.problems import ProblemLog

SUPPORTED_VERSIONS = ((1, 4), (1, 5), (1, 6), (1, 7))

_UNSUPPORTED_GEOMETRY = {"heightmap", "image", "polyline", "capsule", "ellipsoid"}


def parse_file(path: Path) -> ET.Element:
    """The ``<sdf>`` root of a file; a file that is unreadable or not SDF is a ValueError naming it."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ValueError(f"cannot read SDF file {path}: {exc}") from exc
    if root.tag != "sdf":
        raise ValueError(f"{path} is not an SDF file: its root element is <{root.tag}>, not <sdf>")
    return root


def version(text: str | None) -> tuple[int, int] | None:
    """``"1.6"`` as ``(1, 6)``; None for a missing or malformed version."""
    try:
        major, minor = (text or "").strip().split(".")[:2]
        return int(major), int(minor)
    except ValueError:
        return None


def check_version(root: ET.Element, path: Path, problems: ProblemLog) -> None:
    """Warn (not fail) for a version outside 1.4 to 1.7: most such files still read correctly as 1.7."""
    if version(root.get("version")) not in SUPPORTED_VERSIONS:
        problems.warning(
            str(path), "sdf", f"version {root.get('version')!r} is outside 1.4 to 1.7; reading it as 1.7"
        )


def report_unknown(problems: ProblemLog, file: Path, element: str, tag: str) -> None:
    """An element this reader does not read: known-unsupported geometry says so, anything else is unknown."""
    if tag in ("actor", "road", "population", *_UNSUPPORTED_GEOMETRY):
        problems.error(str(file), element, f"<{tag}> is not supported; its geometry is left out")
    else:
        problems.error(str(file), element, f"unknown element <{tag}>")


def numbers(text: str | None, count: int, what: str, positive: bool = False) -> tuple[float, ...]:
    """``count`` finite numbers from an element's text (``what`` names it in the error)."""
    fields = (text or "").split()
    try:
        values = tuple(float(f) for f in fields)
    except ValueError as exc:
        raise ValueError(f"{what} must be {count} numbers, got {text!r}") from exc
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what} must be {count} finite numbers, got {text!r}")
    if positive and not all(v > 0.0 for v in values):
        raise ValueError(f"{what} must be positive, got {text!r}")
    return values

"""What the SDF reader hands on: plain records of models, links and visuals, with no XML left in them.

Assembly (:mod:`..assemble`) and its tests build and read these records without an SDF file, so
they live apart from the reader.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from sage.scenes.importers.surfaces import Surface

PrimitiveKind = Literal["box", "cylinder", "sphere", "plane", "mesh"]


@dataclass(frozen=True)
class ImportedVisual:
    """One visual: its surfaces in its geometry frame and where that frame is in the world.

    ``primitive`` and ``dims_m`` keep what the geometry was (box size; cylinder radius and length;
    sphere radius; plane size; a mesh's scale) so that upright boxes and cylinders can stay exact
    primitives in the scene.
    """

    element: str
    T_world: np.ndarray
    primitive: PrimitiveKind
    dims_m: tuple[float, ...]
    surfaces: tuple[Surface, ...]


@dataclass(frozen=True)
class ImportedLink:
    name: str
    visuals: tuple[ImportedVisual, ...]


@dataclass(frozen=True)
class ImportedModel:
    """A model instance with its links and nested models; ``uri_name`` is NAME of ``model://NAME``."""

    name: str
    uri_name: str | None
    file: str
    element: str
    T_world: np.ndarray
    links: tuple[ImportedLink, ...]
    models: tuple[ImportedModel, ...]

    def names(self) -> list[str]:
        """Names to label the model by, most specific first."""
        return [n for n in (self.name, self.uri_name) if n]


@dataclass(frozen=True)
class ImportedWorld:
    name: str
    file: str
    models: tuple[ImportedModel, ...]

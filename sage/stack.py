"""Building every core from one config: what the synchronous runner and the demo share.

``StackConfig`` holds each service's config under its name; ``build_cores`` turns it into the cores
that the Zenoh adapters would otherwise run in separate processes (DESIGN.md rule 2).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pydantic import Field

from sage.common.config import StrictModel
from sage.common.text_encoder import shared_text_encoder
from sage.services.coordinator.config import CoordinatorConfig
from sage.services.coordinator.core import CoordinatorCore
from sage.services.detector.config import DetectorConfig
from sage.services.detector.core import DetectorCore, make_detector_backend
from sage.services.memory.config import MemoryConfig
from sage.services.memory.core import MemoryCore
from sage.services.memory.embedding import build_backend
from sage.services.scorer.config import ScorerConfig
from sage.services.scorer.core import ScorerCore, make_scorer_backend
from sage.services.sim.config import SimConfig
from sage.services.sim.core import SimCore
from sage.services.sim.scene import MeshData, Scene, load_meshes, load_scene, mesh_files


class StackConfig(StrictModel):
    """Configs of all five services, as one file (``sage eval --config``, ``sage demo``)."""

    sim: SimConfig = Field(default_factory=SimConfig)
    scorer: ScorerConfig = Field(default_factory=ScorerConfig)
    detector: DetectorConfig = Field(default_factory=DetectorConfig)
    memory: MemoryConfig = Field(default_factory=MemoryConfig)
    coordinator: CoordinatorConfig = Field(default_factory=CoordinatorConfig)


@dataclass
class Cores:
    sim: SimCore
    scorer: ScorerCore
    detector: DetectorCore
    memory: MemoryCore
    coordinator: CoordinatorCore


def load_scene_dir(directory: str | Path) -> tuple[Scene, dict[str, MeshData]]:
    """A scene and its meshes (imported scenes carry mesh files next to scene.json)."""
    scene = load_scene(directory)
    meshes = load_meshes(scene, directory) if mesh_files(scene) else {}
    return scene, meshes


def build_cores(
    config: StackConfig, scene: Scene, seed: int, meshes: dict[str, MeshData] | None = None
) -> Cores:
    text = shared_text_encoder()
    return Cores(
        sim=SimCore(scene, config.sim, seed, meshes or None),
        scorer=ScorerCore(config.scorer, make_scorer_backend(config.scorer)),
        detector=DetectorCore(config.detector, make_detector_backend(config.detector)),
        memory=MemoryCore(config.memory, build_backend(config.memory, text), text),
        coordinator=CoordinatorCore(config.coordinator),
    )

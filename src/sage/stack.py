"""Building every core from one config: what the synchronous runners and the demo share.

``StackConfig`` holds each service's config under its name; ``build_cores`` turns it into the cores
that the Zenoh adapters would otherwise run in separate processes (DESIGN.md rule 2).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pydantic import Field, model_validator

from sage.common.config import StrictModel
from sage.common.scene import MeshData, Scene, load_meshes, load_scene, mesh_files
from sage.common.text_encoder import shared_text_encoder
from sage.services.coordinator.config import CoordinatorConfig
from sage.services.coordinator.core import CoordinatorCore
from sage.services.detector.config import DetectorConfig
from sage.services.detector.core import DETECTOR_BACKENDS, DetectorCore
from sage.services.memory.config import MemoryConfig
from sage.services.memory.core import MemoryCore
from sage.services.memory.embedding import MEMORY_BACKENDS
from sage.services.scorer.config import ScorerConfig
from sage.services.scorer.core import SCORER_BACKENDS, ScorerCore
from sage.services.sim.config import SimConfig
from sage.services.sim.core import SimCore
from sage.shared_quantities import check_shared_quantities


class StackConfig(StrictModel):
    """Configs of all five services, as one file (``sage eval --config``, ``sage demo``)."""

    sim: SimConfig = Field(default_factory=SimConfig)
    scorer: ScorerConfig = Field(default_factory=ScorerConfig)
    detector: DetectorConfig = Field(default_factory=DetectorConfig)
    memory: MemoryConfig = Field(default_factory=MemoryConfig)
    coordinator: CoordinatorConfig = Field(default_factory=CoordinatorConfig)

    @model_validator(mode="after")
    def _shared_quantities_agree(self) -> StackConfig:
        """Camera HFOV and base radius, configured in sim and coordinator alike, must be the same."""
        check_shared_quantities(self.sim, self.coordinator)
        return self


@dataclass
class Cores:
    """The five cores of one robot's stack and the config they were built from."""

    config: StackConfig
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
    return Cores(
        config=config,
        sim=SimCore(scene, config.sim, seed, meshes or None),
        scorer=build_scorer(config),
        detector=build_detector(config),
        memory=build_memory(config),
        coordinator=CoordinatorCore(config.coordinator),
    )


def build_scorer(config: StackConfig) -> ScorerCore:
    return ScorerCore(config.scorer, SCORER_BACKENDS.build(config.scorer))


def build_detector(config: StackConfig) -> DetectorCore:
    return DetectorCore(config.detector, DETECTOR_BACKENDS.build(config.detector))


def build_memory(config: StackConfig) -> MemoryCore:
    """One robot's memory, or the one a fleet shares (:mod:`sage.fleet_runner`)."""
    return MemoryCore(config.memory, MEMORY_BACKENDS.build(config.memory, shared_text_encoder()))

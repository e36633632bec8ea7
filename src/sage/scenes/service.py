"""The simulator service as the stack runs it (``sage run sim``, ``sage up``, the containers).

The service in :mod:`sage.services.sim.adapter` only reads scene directories, so that a service never
imports the toolkit above it; this subclass, registered as ``sim`` in :mod:`sage.registry`, fills its
scene hook with the procedural generator when no ``scene_dir`` is configured.
"""

from __future__ import annotations

from sage.common.scene import MeshData, Scene
from sage.scenes.generator import generate_scene
from sage.services.sim.adapter import SimService


class SeededSimService(SimService):
    """The simulator on ``scene_dir`` if one is set, else on the generated home of ``scene_seed``."""

    def load_scene(self) -> tuple[Scene, dict[str, MeshData] | None]:
        if self.config.scene_dir:
            return super().load_scene()
        return generate_scene(self.config.scene_seed), None

"""The memory on a home from the simulator's generator, seen from the middle of every room."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.common.text_encoder import TextEncoder
from sage.scenes.generator import generate_scene
from sage.services.memory.config import MemoryConfig
from sage.services.memory.core import MemoryCore
from sage.services.memory.embedding import MEMORY_BACKENDS
from sage.services.sim.config import SimConfig
from sage.services.sim.core import RGBDObservation, SimCore

from .conftest import observed_instances

WELL_OBSERVED_CELLS = 300  # 5 cm cells of visible surface: comfortably above N_min = 100 points
UNRELATED_BELOW = 0.5  # text similarity under which two categories count as unrelated


def _survey(sim: SimCore) -> list[RGBDObservation]:
    """Eight headings from the navigable cell nearest each room's centre."""
    gt = sim.ground_truth
    frames = []
    for room in sim.scene.rooms:
        iy, ix = np.nonzero(gt.navigable & (gt.room_ids == room.id))
        if iy.size == 0:
            continue
        centres = np.array([gt.grid.cell_center(int(a), int(b)) for a, b in zip(iy, ix, strict=True)])
        x, y = centres[np.argmin(np.linalg.norm(centres - np.mean(room.polygon_xy, axis=0), axis=1))]
        for k in range(8):
            sim.reset(start_pose=(float(x), float(y), k * math.pi / 4.0))
            frames.append(sim.render_rgbd())
    return frames


@pytest.mark.slow
def test_categories_of_a_generated_home_are_found_at_their_instances(text_encoder: TextEncoder) -> None:
    sim = SimCore(generate_scene(0), SimConfig(), seed=0)
    frames = _survey(sim)
    config = MemoryConfig()
    core = MemoryCore(config, MEMORY_BACKENDS.build(config, text_encoder))
    for i, frame in enumerate(frames):
        core.integrate(frame.rgb, frame.depth, frame.K, frame.T_map_cam, float(i), frame.truth())
    seen = observed_instances([(f.depth, f.instance_ids, f.K, f.T_map_cam) for f in frames])
    category = {i: sim.ground_truth.instances[i].category for i in seen}
    targets = sorted({category[i] for i, (_, cells) in seen.items() if cells >= WELL_OBSERVED_CELLS})
    assert {"bed", "sofa"} <= set(targets)

    def nearest(position: tuple[float, float, float]) -> tuple[int, float]:
        distances = {i: float(np.linalg.norm(np.array(position) - c)) for i, (c, _) in seen.items()}
        best = min(distances, key=distances.__getitem__)
        return best, distances[best]

    found = []
    for target in targets:
        nodes = core.query(target).nodes
        instance, distance = nearest(nodes[0].position)
        ok = category[instance] == target and distance <= 0.3
        for node in nodes[1:]:
            other = category[nearest(node.position)[0]]
            if text_encoder.similarity(other, target) < UNRELATED_BELOW:
                ok &= node.score < nodes[0].score
        found.append(ok)
        if target in ("bed", "sofa"):
            assert ok, f"{target}: best node {nodes[0]} is {distance:.2f} m from a {category[instance]}"
    # objects on or against others (a tv on its stand, a sink in a counter) merge into one cluster
    # when both regions are retrieved, so not every category can win
    assert np.mean(found) >= 0.8, dict(zip(targets, found, strict=True))

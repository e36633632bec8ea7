"""Negative evidence on the real TSDF: a region seen empty decays and disappears, one hidden behind a
wall does not, one seen again recovers; snapshots keep the beliefs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sage.common.text_encoder import TextEncoder
from sage.services.memory.config import MemoryConfig
from sage.services.memory.core import MemoryCore
from sage.services.memory.embedding import MEMORY_BACKENDS
from sage.services.memory.results import IntegrateResult, MemoryNode, reply_message
from sage.services.memory.snapshot import MemoryState

from .conftest import Box, SyntheticRoom

WIDTH, HEIGHT = 320, 240
K = SyntheticRoom.intrinsics(WIDTH, HEIGHT)
ROOM = ((0.013, 0.027, 0.0), (6.013, 5.027, 2.5))
TABLE = Box(1, "table", (3.2, 2.0, 0.0), (4.4, 2.8, 0.75), (0.6, 0.4, 0.2))
CHAIR = Box(2, "chair", (4.9, 0.9, 0.0), (5.4, 1.4, 0.9), (0.2, 0.6, 0.2))
WALL = Box(0, "wall", (2.4, 0.027, 0.0), (2.5, 5.027, 2.5), (0.7, 0.7, 0.7))  # structure, not segmented
WITH_TABLE = SyntheticRoom(*ROOM, [TABLE, CHAIR])
EMPTIED = SyntheticRoom(*ROOM, [CHAIR])
WALLED = SyntheticRoom(*ROOM, [CHAIR, WALL])


def _core(text_encoder: TextEncoder, enabled: bool = True) -> MemoryCore:
    """Revision on, the keyframe gate opened (each test pose is a keyframe), no segmentation noise."""
    config = MemoryConfig.model_validate(
        {
            "tsdf": {"block_count": 5_000},
            "keyframe": {"translation_m": 0.05},
            "sim": {"split_probability": 0.0, "merge_probability": 0.0},
            "revision": {"enabled": enabled},
        }
    )
    return MemoryCore(config, MEMORY_BACKENDS.build(config, text_encoder))


def _poses(x: float, count: int, aim: tuple[float, float] = (3.8, 1.9)) -> list[np.ndarray]:
    """``count`` cameras at ``x`` spread along y, each looking at ``aim`` (the table and the chair)."""
    poses = []
    for y in np.linspace(1.2, 3.2, count):
        yaw = math.atan2(aim[1] - y, aim[0] - x)
        poses.append(SyntheticRoom.camera_pose(x, float(y), yaw, pitch_rad=math.radians(20)))
    return poses


def _see(core: MemoryCore, room: SyntheticRoom, poses: list[np.ndarray]) -> list[IntegrateResult]:
    results = []
    for T in poses:
        rgb, depth, truth = room.render(T, K, WIDTH, HEIGHT)
        results.append(core.integrate(rgb, depth, K, T, float(len(results)), truth))
        assert results[-1].accepted, results[-1].reason
    return results


def _near(core: MemoryCore, prompt: str, box: Box, within_m: float = 0.5) -> list[MemoryNode]:
    return [
        n
        for n in core.query(prompt).nodes
        if np.linalg.norm(np.array(n.position[:2]) - box.centroid[:2]) <= within_m
    ]


@pytest.fixture(scope="module")
def survey(text_encoder: TextEncoder) -> MemoryState:
    """The room with its table and chair seen from four viewpoints (once per module)."""
    core = _core(text_encoder)
    _see(core, WITH_TABLE, _poses(1.2, 4))
    assert _near(core, "table", TABLE), "the survey must map the table"
    assert _near(core, "chair", CHAIR), "the survey must map the chair"
    return core.export_state()


def _surveyed(text_encoder: TextEncoder, survey: MemoryState) -> MemoryCore:
    core = _core(text_encoder)
    core.import_state(survey)
    return core


def test_a_region_seen_empty_decays_and_disappears(text_encoder: TextEncoder, survey: MemoryState) -> None:
    core = _surveyed(text_encoder, survey)
    before = max(n.confidence for n in _near(core, "table", TABLE))
    chair_before = max(n.confidence for n in _near(core, "chair", CHAIR))
    results = _see(core, EMPTIED, _poses(1.0, 3) + _poses(1.4, 3))
    assert all(r.regions_missed > 0 for r in results)
    assert sum(r.regions_removed for r in results) > 0
    assert not _near(core, "table", TABLE), "a table seen gone must not be returned"
    assert before > 0.9
    chair = _near(core, "chair", CHAIR)
    assert chair and max(n.confidence for n in chair) >= chair_before, "the chair is still there"


def test_the_decay_is_gradual_and_bounded(text_encoder: TextEncoder, survey: MemoryState) -> None:
    core = _surveyed(text_encoder, survey)
    confidences = [max(n.confidence for n in _near(core, "table", TABLE))]
    for T in _poses(1.0, 3):
        _see(core, EMPTIED, [T])
        near = _near(core, "table", TABLE)
        assert near, "three misses after a well-seen table leave it above the return floor"
        confidences.append(max(n.confidence for n in near))
    assert confidences == sorted(confidences, reverse=True) and confidences[-1] < confidences[0]
    assert confidences[-1] > 0.5


def test_a_region_hidden_behind_a_wall_does_not_decay(text_encoder: TextEncoder, survey: MemoryState) -> None:
    core = _surveyed(text_encoder, survey)
    before = max(n.confidence for n in _near(core, "table", TABLE))
    results = _see(core, WALLED, _poses(1.0, 3) + _poses(1.4, 3))
    assert all(r.regions_missed == 0 and r.regions_removed == 0 for r in results)
    after = _near(core, "table", TABLE)
    assert after and max(n.confidence for n in after) == pytest.approx(before)


def test_a_region_seen_again_recovers(text_encoder: TextEncoder, survey: MemoryState) -> None:
    core = _surveyed(text_encoder, survey)
    _see(core, EMPTIED, _poses(1.0, 5))
    assert not _near(core, "table", TABLE), "five misses put it below the return floor"
    _see(core, WITH_TABLE, _poses(1.4, 2))
    back = _near(core, "table", TABLE)
    assert back, "the table seen again is returned again"
    first = max(n.confidence for n in back)
    _see(core, WITH_TABLE, _poses(1.6, 2))
    assert max(n.confidence for n in _near(core, "table", TABLE)) > first


def test_without_revision_nothing_decays(text_encoder: TextEncoder) -> None:
    core = _core(text_encoder, enabled=False)
    _see(core, WITH_TABLE, _poses(1.2, 4))
    results = _see(core, EMPTIED, _poses(1.0, 3) + _poses(1.4, 3))
    assert all(r.regions_missed == 0 and r.regions_removed == 0 for r in results)
    table = _near(core, "table", TABLE)
    assert table and all(n.confidence == 1.0 for n in table)


def test_snapshots_keep_the_beliefs(text_encoder: TextEncoder, survey: MemoryState, tmp_path: Path) -> None:
    core = _surveyed(text_encoder, survey)
    _see(core, EMPTIED, _poses(1.0, 2))
    core.save(tmp_path / "m.sagemem")
    copy = _core(text_encoder)
    copy.load(tmp_path / "m.sagemem")
    assert [n.confidence for n in copy.query("table").nodes] == [
        n.confidence for n in core.query("table").nodes
    ]
    _see(core, EMPTIED, _poses(1.4, 4))
    _see(copy, EMPTIED, _poses(1.4, 4))
    assert not _near(copy, "table", TABLE) and not _near(core, "table", TABLE)


def test_revision_parameters_must_be_ordered() -> None:
    with pytest.raises(ValueError, match="remove_floor_log_odds < return_floor_log_odds"):
        MemoryConfig.model_validate({"revision": {"return_floor_log_odds": 3.0}})


def test_query_replies_carry_the_confidence(text_encoder: TextEncoder, survey: MemoryState) -> None:
    core = _surveyed(text_encoder, survey)
    _see(core, EMPTIED, _poses(1.0, 2))
    result = core.query("table")
    reply = reply_message(result, False, 0.0)
    assert [n.confidence for n in reply.nodes] == pytest.approx([n.confidence for n in result.nodes])
    assert any(n.confidence < 0.9 for n in reply.nodes)

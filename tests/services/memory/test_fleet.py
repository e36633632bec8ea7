"""Fleet mode: the config's checks, and two robots with differently placed maps sharing one real TSDF."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError

from sage.common.geometry.frames import planar_transform
from sage.common.text_encoder import TextEncoder
from sage.services.memory.adapter import MemoryServiceConfig
from sage.services.memory.core import MemoryCore
from sage.services.memory.embedding import MEMORY_BACKENDS
from sage.services.memory.fleet import FleetConfig, FleetFrames
from sage.services.memory.origins import OriginTable

from .conftest import SyntheticRoom, survey_poses

WIDTH, HEIGHT = 320, 240
K = SyntheticRoom.intrinsics(WIDTH, HEIGHT)
B_IN_COMMON = (2.0, -1.0, 90.0)
"""Robot B's map origin in the common frame (robot A's map is the common frame)."""


@pytest.mark.parametrize(
    ("fleet", "message"),
    [
        ({"robots": ["robot0", "robot0"]}, "more than once"),
        ({"robots": ["robot 1"]}, "is not a robot id"),
        ({"robots": ["robot0"], "map_from_robot": {"robot7": [0, 0, 0]}}, "'robot7', which is not in"),
        ({"robots": ["robot0"], "map_from_robot": {"robot0": [1.0, 2.0]}}, "map_from_robot.robot0"),
        ({"robots": ["robot0"], "map_from_robot": {"robot0": [1.0, "nan", 0.0]}}, "must be finite"),
        ({"robots": ["robot0"], "map_from_robot": {"robot0": [1.0, 0.0, math.inf]}}, "must be finite"),
        ({"robots": ["robot0"], "map_from_robot": {"robot0": [2e5, 0.0, 0.0]}}, "beyond 100 km"),
    ],
)
def test_bad_fleet_configs_are_refused_at_load(fleet: dict[str, object], message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        MemoryServiceConfig.model_validate({"fleet": fleet})


def test_without_a_fleet_the_memory_serves_its_own_robot_in_its_own_frame() -> None:
    frames = FleetFrames("robot3", FleetConfig())
    assert frames.robots == ("robot3",)
    np.testing.assert_array_equal(frames.common_from_map("robot3"), np.eye(4))


def test_planar_transform_turns_then_shifts() -> None:
    T = planar_transform(1.0, 2.0, 90.0)
    np.testing.assert_allclose(T @ (1.0, 0.0, 0.5, 1.0), (1.0, 3.0, 0.5, 1.0), atol=1e-12)


def test_origin_table_names_the_bits_and_stops_at_64_robots() -> None:
    table = OriginTable()
    assert (table.bit("a"), table.bit("b"), table.bit("a")) == (1, 2, 1)
    assert table.names_of(3) == ("a", "b") and table.names_of(0) == ()
    for i in range(62):
        table.bit(f"r{i}")
    with pytest.raises(ValueError, match="64 robots"):
        table.bit("one-more")


def test_an_object_seen_by_one_robot_is_answered_in_the_other_robots_frame(
    text_encoder: TextEncoder, room: SyntheticRoom
) -> None:
    """Robot A (map = common frame) looks around at (3.0, 2.5); robot B, whose map is shifted by (2, -1)
    m and turned 90 degrees, looks around at (4.6, 2.4) in the common frame but sends its poses in its own
    map. One TSDF holds both; B's query for the bed (in A's view only) comes back at B's coordinates."""
    config = MemoryServiceConfig.model_validate(
        {
            "tsdf": {"block_count": 5_000},
            "fleet": {"robots": ["robotA", "robotB"], "map_from_robot": {"robotB": list(B_IN_COMMON)}},
        }
    )
    core = MemoryCore(config, MEMORY_BACKENDS.build(config, text_encoder))
    frames = FleetFrames(config.robot_id, config.fleet)
    mapB_from_common = np.linalg.inv(planar_transform(*B_IN_COMMON))
    poses = survey_poses()
    for i, (robot, T_common_cam) in enumerate(
        [("robotA", T) for T in poses[:8]] + [("robotB", T) for T in poses[16:]]
    ):
        rgb, depth, truth = room.render(T_common_cam, K, WIDTH, HEIGHT)
        T_map_cam = T_common_cam if robot == "robotA" else mapB_from_common @ T_common_cam
        result = core.integrate(
            rgb, depth, K, frames.to_common(robot, T_map_cam), float(i), truth, origin=robot
        )
        assert result.accepted, result.reason

    bed = next(box for box in room.objects if box.category == "bed")
    in_common = core.query("bed", with_points=True)
    for robot, T in (("robotA", np.eye(4)), ("robotB", mapB_from_common)):
        answer = frames.into_robot(robot, in_common)
        best = answer.nodes[0]
        expected = (T @ np.append(bed.centroid, 1.0))[:3]
        assert np.linalg.norm(np.array(best.position)[:2] - expected[:2]) < 0.4, (
            robot,
            best.position,
            expected,
        )
        assert "robotA" in best.origins
        assert answer.points is not None and in_common.points is not None
        moved = in_common.points.astype(np.float64) @ T[:3, :3].T + T[:3, 3]
        np.testing.assert_allclose(answer.points, moved, atol=1e-4)

    tv = core.query("tv").nodes[0]  # the tv at x = 5.8 m is in B's view from (4.6, 2.4)
    assert "robotB" in tv.origins
    copy = MemoryCore(config, MEMORY_BACKENDS.build(config, text_encoder))
    copy.import_state(core.export_state())
    assert copy.query("tv").nodes[0].origins == tv.origins
    assert copy.query("bed").nodes[0].origins == in_common.nodes[0].origins

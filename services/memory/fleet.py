"""Fleet mode of the memory: several robots feed one map and each is answered in its own map frame.

Every robot localises in its own SLAM map. The shared memory holds one TSDF and one region dictionary
in a common map frame, and the configuration says where each robot's map lies in it:
``fleet.map_from_robot.<id>: [x_m, y_m, yaw_deg]`` is the planar pose of that robot's map origin in the
common frame (``T_common_map``; z up in both, floors at z = 0, so a planar transform is the whole
alignment). Nothing here estimates the alignment: maps of different robots must be aligned by
configuration (for example by starting every robot's SLAM from the same map, or from poses measured
in one frame). A robot without an entry is taken to share the common frame (identity).

Frames are moved into the common frame before integration (:meth:`FleetFrames.to_common`), and a
query's nodes and points are moved into the asking robot's frame before the reply
(:meth:`FleetFrames.into_robot`).
"""

from __future__ import annotations

import math
import re
from dataclasses import replace

import numpy as np
from pydantic import Field, field_validator, model_validator

from sage.common.config import ROBOT_ID_PATTERN, StrictModel
from sage.common.geometry.frames import planar_transform
from sage.services.memory.origins import MAX_ORIGINS
from sage.services.memory.results import QueryResult


class FleetConfig(StrictModel):
    """The robots a shared memory serves and where each one's map lies in the common frame."""

    robots: list[str] = Field(
        default_factory=list,
        max_length=MAX_ORIGINS,
        description="robot ids served (their sensors/rgbd in, their memory/query answered); empty: robot_id only",
    )
    map_from_robot: dict[str, tuple[float, float, float]] = Field(
        default_factory=dict,
        description="per robot id: [x_m, y_m, yaw_deg] of its map origin in the common frame; missing: identity",
    )

    @field_validator("robots")
    @classmethod
    def _robot_ids(cls, robots: list[str]) -> list[str]:
        for robot in robots:
            if not re.match(ROBOT_ID_PATTERN, robot):
                raise ValueError(f"fleet.robots: {robot!r} is not a robot id (letters, digits, _ and -)")
        duplicates = sorted({r for r in robots if robots.count(r) > 1})
        if duplicates:
            raise ValueError(f"fleet.robots lists {', '.join(duplicates)} more than once")
        return robots

    @model_validator(mode="after")
    def _transforms(self) -> FleetConfig:
        for robot, transform in self.map_from_robot.items():
            if robot not in self.robots:
                raise ValueError(
                    f"fleet.map_from_robot names {robot!r}, which is not in fleet.robots "
                    f"({', '.join(self.robots) or 'empty'})"
                )
            if not all(math.isfinite(v) for v in transform):
                raise ValueError(
                    f"fleet.map_from_robot.{robot} must be finite [x_m, y_m, yaw_deg], got {transform}"
                )
            if max(abs(transform[0]), abs(transform[1])) > 1e5:
                raise ValueError(f"fleet.map_from_robot.{robot}: offsets beyond 100 km, got {transform}")
        return self


class FleetFrames:
    """The robots served and each one's ``T_common_map``."""

    def __init__(self, robot_id: str, fleet: FleetConfig) -> None:
        self.robots: tuple[str, ...] = tuple(fleet.robots) or (robot_id,)
        self._common_from_map = {
            robot: planar_transform(*fleet.map_from_robot.get(robot, (0.0, 0.0, 0.0)))
            for robot in self.robots
        }
        self._map_from_common = {robot: np.linalg.inv(T) for robot, T in self._common_from_map.items()}

    def common_from_map(self, robot: str) -> np.ndarray:
        return self._common_from_map[robot]

    def to_common(self, robot: str, T_map_cam: np.ndarray) -> np.ndarray:
        """A camera pose in ``robot``'s map as a pose in the common frame."""
        return self._common_from_map[robot] @ T_map_cam

    def into_robot(self, robot: str, result: QueryResult) -> QueryResult:
        """A query result of the common frame with its node positions and points in ``robot``'s map."""
        T = self._map_from_common[robot]
        nodes = [replace(n, position=_moved(T, np.asarray(n.position))) for n in result.nodes]
        points = result.points
        if points is not None:
            points = (points.astype(np.float64) @ T[:3, :3].T + T[:3, 3]).astype(np.float32)
        return replace(result, nodes=nodes, points=points)


def _moved(T: np.ndarray, point: np.ndarray) -> tuple[float, float, float]:
    x, y, z = T[:3, :3] @ point + T[:3, 3]
    return float(x), float(y), float(z)

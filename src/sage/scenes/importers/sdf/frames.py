"""SDF poses as world transforms: each ``<pose>`` relative to its parent, or in SDF 1.7 to ``relative_to``.

A pose may name a frame declared later in the same scope, so frames are collected first and
resolved on demand (with a cycle check) rather than in document order.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from sage.scenes.importers.transforms import parse_pose


@dataclass
class Frame:
    """A named frame of a scope: its pose element and the frame it is relative to by default."""

    pose: ET.Element | None
    default_parent: str | None
    element: str


@dataclass
class Scope:
    """The frames of a world or model that ``relative_to`` may name, resolved to world transforms."""

    T_world: np.ndarray
    file: str
    element: str
    world_level: bool
    frames: dict[str, Frame] = field(default_factory=dict)
    _resolved: dict[str, np.ndarray] = field(default_factory=dict)
    _resolving: set[str] = field(default_factory=set)

    def frame(self, name: str | None) -> np.ndarray:
        """World transform of a frame of this scope (None, ``__model__`` or ``world``: the scope's own)."""
        if name is None or name in ("", "__model__") or (self.world_level and name == "world"):
            return self.T_world
        if name == "world":
            return np.eye(4)
        if name in self._resolved:
            return self._resolved[name]
        if name not in self.frames:
            raise ValueError(f"relative_to={name!r} names no frame, link or model of {self.element}")
        if name in self._resolving:
            raise ValueError(f"the poses of {self.element} refer to each other in a cycle through {name!r}")
        self._resolving.add(name)
        entry = self.frames[name]
        T = self.pose(entry.pose, entry.default_parent)
        self._resolving.discard(name)
        self._resolved[name] = T
        return T

    def pose(self, pose: ET.Element | None, default_parent: str | None) -> np.ndarray:
        """World transform of a ``<pose>`` element of this scope (missing: the parent frame itself)."""
        if pose is None:
            return self.frame(default_parent)
        if pose.get("frame"):
            raise ValueError(f"<pose frame={pose.get('frame')!r}> (SDF 1.5/1.6 frames) is not supported")
        if pose.get("rotation_format", "euler_rpy") != "euler_rpy" or pose.get("degrees", "false") != "false":
            raise ValueError("only <pose> as 'x y z roll pitch yaw' in radians is supported (SDF 1.4 to 1.7)")
        parent = pose.get("relative_to") or default_parent
        return self.frame(parent) @ parse_pose(pose.text)


def visual_pose(visual: ET.Element, scope: Scope, T_link: np.ndarray) -> np.ndarray:
    """World transform of a ``<visual>``: its link's frame, unless ``relative_to`` names another."""
    pose = visual.find("pose")
    if pose is not None and pose.get("relative_to"):
        return scope.pose(pose, None)
    if pose is not None and pose.get("frame"):
        raise ValueError(f"<pose frame={pose.get('frame')!r}> (SDF 1.5/1.6 frames) is not supported")
    return T_link @ parse_pose(pose.text if pose is not None else None)

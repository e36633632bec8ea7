"""Changing homes: objects moved, removed or added between the queries of an episode.

A persistent memory is only tested by a home that changes: a chair is moved, a bag taken away, a second
lamp brought in. :func:`change_home` draws such changes from a seeded generator and returns the new
scene; :meth:`SimCore.change_scene <sage.services.sim.core.SimCore.change_scene>` swaps it in (ray
caster, camera renderer, lidar and ground truth are rebuilt from it, the robot's own map is not), so
the evaluation judges later queries against where things are now.

Rules, so that every query stays answerable and the draws do not depend on the policy:

* **moved** objects stand on the floor (``pose.z_m == 0``: not a picture on a wall or a lamp on a
  table). A move prefers instances of the ``focus`` categories (the episode's queries still to come),
  lands at least ``min_shift_m`` from where the object stood, at a random right-angle heading; an
  object moves at most once per change set;
* **removed** objects are any, except the last instance of a ``keep`` category (the episode's
  queries), so no query loses its target;
* **added** objects are copies (a new id, above every id the scene held before the change; the same
  parts and colour) of a floor-standing object, placed as a move is;
* a placement is kept only if its footprint lies inside the rooms, ``clearance_m`` from every wall and
  object, and every object of the new scene can still be reached (a success cell in the largest
  navigable region); ``placement_tries`` candidates are drawn before the change is given up (and
  reported as such).

The robot enters only as a keep-out disc (:func:`apply_home_changes`): a placement drawn within
``ROBOT_KEEP_OUT_M`` of it is not made and not redrawn, so every arm of an episode sees the same draws
until that happens (rarely: the home is large, the disc small).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import Field

from sage.common.config import StrictModel
from sage.common.scene import MeshData, ObjectPose, Scene, SceneObject
from sage.services.sim.config import BaseConfig, GroundTruthConfig
from sage.services.sim.core import SimCore
from sage.services.sim.geometry import paint_footprint, part_solid, rasterize, scene_solids
from sage.services.sim.ground_truth import GroundTruth
from sage.services.sim.navgrid import components, near_mask

ChangeKind = Literal["move", "remove", "add"]
ROBOT_KEEP_OUT_M = 0.5
"""Placements this close to the robot's disc are undone where they are applied."""


class HomeChangeConfig(StrictModel):
    """How many objects change before each query after the first (0, 0, 0: a static home)."""

    moves: int = Field(default=0, ge=0, le=50, description="objects moved before each later query")
    removals: int = Field(default=0, ge=0, le=50, description="objects removed before each later query")
    additions: int = Field(default=0, ge=0, le=50, description="objects added before each later query")
    seed: int = Field(default=0, ge=0, description="with the episode's scene and start, picks the changes")
    min_shift_m: float = Field(default=1.5, ge=0.0, le=50.0, description="a moved object lands this far away")
    clearance_m: float = Field(
        default=0.1, ge=0.0, le=2.0, description="free space kept around a placed object's footprint"
    )
    placement_tries: int = Field(default=50, ge=1, le=10_000, description="candidate poses per placement")

    @property
    def enabled(self) -> bool:
        return self.moves + self.removals + self.additions > 0


@dataclass(frozen=True)
class HomeChange:
    """One change: what happened to which object, from where to where (xy of its pose; None: absent)."""

    kind: ChangeKind
    object_id: int
    category: str
    before_xy: tuple[float, float] | None
    after_xy: tuple[float, float] | None
    applied: bool = True
    """False where no placement was found (``after_xy`` None) or the one drawn was next to the robot."""

    def to_json(self) -> dict[str, Any]:
        def xy(p: tuple[float, float] | None) -> list[float] | None:
            return None if p is None else [round(p[0], 3), round(p[1], 3)]

        return {
            "kind": self.kind,
            "object_id": self.object_id,
            "category": self.category,
            "before_xy": xy(self.before_xy),
            "after_xy": xy(self.after_xy),
            "applied": self.applied,
        }


def change_home(
    scene: Scene,
    config: HomeChangeConfig,
    ground_truth: GroundTruthConfig,
    base: BaseConfig,
    rng: np.random.Generator,
    focus: Collection[str] = (),
    keep: Collection[str] = (),
    meshes: Mapping[str, MeshData] | None = None,
    keep_out: tuple[float, float, float] | None = None,
) -> tuple[Scene, list[HomeChange]]:
    """The scene after ``config``'s removals, moves and additions (in that order), and what changed.

    ``keep_out`` is a disc ``(x, y, radius)`` (the robot's) that no placement may come within: a
    placement drawn there is not made (the change is reported with ``applied`` False)."""
    changes: list[HomeChange] = []
    next_id = max((o.id for o in scene.objects), default=0) + 1  # before removals: ids are not reused
    for _ in range(config.removals):
        scene = _remove(scene, rng, keep, changes)
    placer = _Placer(config, ground_truth, base, rng, meshes or {}, keep_out)
    for _ in range(config.moves):
        moved = {c.object_id for c in changes if c.kind == "move"}
        movable = [o for o in scene.objects if o.pose.z_m == 0.0 and o.id not in moved]
        focused = [o for o in movable if o.category in focus]
        pool = focused or movable
        if not pool:
            break
        obj = pool[int(rng.integers(len(pool)))]
        scene = placer.place(scene, obj, "move", changes)
    for _ in range(config.additions):
        standing = [o for o in scene.objects if o.pose.z_m == 0.0]
        if not standing:
            break
        model = standing[int(rng.integers(len(standing)))]
        copy = model.model_copy(update={"id": next_id})
        next_id += 1
        scene = placer.place(scene, copy, "add", changes)
    return scene, changes


def apply_home_changes(
    sim: SimCore,
    config: HomeChangeConfig,
    rng: np.random.Generator,
    focus: Collection[str] = (),
    keep: Collection[str] = (),
) -> list[HomeChange]:
    """Draw ``config``'s changes for the simulator's scene and swap them in; no placement comes within
    ``ROBOT_KEEP_OUT_M`` of the robot's disc (where it would stand on it or box it into a pocket)."""
    x, y, _ = sim.base_pose()
    scene, changes = change_home(
        sim.scene,
        config,
        sim.config.ground_truth,
        sim.config.base,
        rng,
        focus,
        keep,
        sim.meshes,
        keep_out=(x, y, sim.config.base.radius_m + ROBOT_KEEP_OUT_M),
    )
    sim.change_scene(scene)
    return changes


def _remove(
    scene: Scene, rng: np.random.Generator, keep: Collection[str], changes: list[HomeChange]
) -> Scene:
    counts: dict[str, int] = {}
    for o in scene.objects:
        counts[o.category] = counts.get(o.category, 0) + 1
    removable = [o for o in scene.objects if o.category not in keep or counts[o.category] > 1]
    if not removable:
        return scene
    obj = removable[int(rng.integers(len(removable)))]
    changes.append(HomeChange("remove", obj.id, obj.category, (obj.pose.x_m, obj.pose.y_m), None))
    return scene.model_copy(update={"objects": [o for o in scene.objects if o.id != obj.id]})


class _Placer:
    """Draws poses for an object (moved or added) that pass the module docstring's checks."""

    def __init__(
        self,
        config: HomeChangeConfig,
        ground_truth: GroundTruthConfig,
        base: BaseConfig,
        rng: np.random.Generator,
        meshes: Mapping[str, MeshData],
        keep_out: tuple[float, float, float] | None,
    ) -> None:
        self._config, self._gt_config, self._base, self._rng, self._meshes = (
            config,
            ground_truth,
            base,
            rng,
            meshes,
        )
        self._keep_out = keep_out

    def place(self, scene: Scene, obj: SceneObject, kind: ChangeKind, changes: list[HomeChange]) -> Scene:
        others = [o for o in scene.objects if o.id != obj.id]
        rest = scene.model_copy(update={"objects": others})
        gt = GroundTruth(rest, self._gt_config, self._base, self._meshes)
        blocked = rasterize(gt.grid, scene_solids(rest, self._meshes), -math.inf, math.inf)
        blocked = near_mask(blocked, self._config.clearance_m, gt.grid.resolution_m) | (gt.room_ids == 0)
        cells = np.flatnonzero(gt.navigable)
        before = (obj.pose.x_m, obj.pose.y_m) if kind == "move" else None
        for _ in range(self._config.placement_tries):
            if cells.size == 0:
                break
            iy, ix = divmod(int(cells[self._rng.integers(cells.size)]), gt.grid.cols)
            x, y = gt.grid.cell_center(iy, ix)
            if before is not None and math.hypot(x - before[0], y - before[1]) < self._config.min_shift_m:
                continue
            yaw = float(self._rng.integers(4)) * math.pi / 2.0
            placed = obj.model_copy(update={"pose": ObjectPose(x_m=x, y_m=y, z_m=0.0, yaw_rad=yaw)})
            footprint = np.zeros(gt.grid.shape, bool)
            for part in placed.parts:
                paint_footprint(footprint, gt.grid, part_solid(placed, part, self._meshes))
            if (footprint & blocked).any():
                continue
            candidate = scene.model_copy(update={"objects": [*others, placed]})
            if self._all_reachable(candidate):
                if self._kept_out(footprint, gt):  # drawn next to the robot: not made
                    changes.append(HomeChange(kind, obj.id, obj.category, before, (x, y), applied=False))
                    return scene
                changes.append(HomeChange(kind, obj.id, obj.category, before, (x, y)))
                return candidate
        changes.append(HomeChange(kind, obj.id, obj.category, before, None, applied=False))
        return scene

    def _kept_out(self, footprint: np.ndarray, gt: GroundTruth) -> bool:
        """Whether the footprint comes within the keep-out disc (the robot's): the draw is given up, not
        redrawn, so the draws stay those of an episode without the robot until this happens."""
        if self._keep_out is None:
            return False
        x, y, radius = self._keep_out
        rows, cols = np.nonzero(footprint)
        cx = gt.grid.origin_x_m + (cols + 0.5) * gt.grid.resolution_m
        cy = gt.grid.origin_y_m + (rows + 0.5) * gt.grid.resolution_m
        return bool((np.hypot(cx - x, cy - y) <= radius + gt.grid.resolution_m).any())

    def _all_reachable(self, scene: Scene) -> bool:
        gt = GroundTruth(scene, self._gt_config, self._base, self._meshes)
        labels, count = components(gt.navigable)
        if count == 0:
            return False
        largest = labels == 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
        return all((gt.success_mask([o.id]) & largest).any() for o in scene.objects)

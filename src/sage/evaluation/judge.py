"""Judging one query against the simulator's ground truth (DESIGN.md section 7, thesis section 4.5).

Two success definitions are reported. **Standard**: the robot declared the target found, stands within
``success_distance_m`` (1.0 m) of an instance of the target category, and that instance is visible in
the final frame. **Thesis** (section 4.5): the robot ended the query by declaring the target found (the
thesis verifies "correct target visibility and episode termination", so a timeout is no success) and an
instance of the target category is visible in the final frame, wherever the robot stands. An
open-vocabulary target ("something to sleep on") names a set of categories
(:mod:`~sage.evaluation.targets`); any instance of any of them counts, and the judgement records the
mapping. SPL
(thesis eq. 41) divides the shortest geodesic path from the query's start to the nearest point from
which success is possible (within the success distance with a target in view: :mod:`success_region`)
by the larger of it and the executed path, times success. The shortest path is the any-angle one
(:func:`~sage.evaluation.paths.any_angle_path`); the 8-connected grid length is kept beside it. An
executed path shorter than it (possible: the success region is an approximation of "success is
possible here") gives SPL 1 and is flagged, not hidden.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np

from sage.common.schemas import SearchResult
from sage.runner import QueryRun
from sage.services.sim.core import SimCore

from .paths import any_angle_path
from .success_region import success_region, target_instances
from .targets import TargetMapping

FailureMode = Literal[
    "stopped_at_wrong_object", "did_not_see_goal", "ignored_target", "navigation_failure", "timeout"
]

MIN_VISIBLE_PX = 200
"""Pixels (of 320x240) an instance must cover to count as visible; about 0.26 % of the image."""


@dataclass(frozen=True)
class QueryJudgement:
    prompt: str
    category: str
    outcome: str
    reason: str
    success: bool
    success_thesis: bool
    spl: float
    spl_thesis: float
    shortest_path_m: float
    path_length_m: float
    sim_time_s: float
    distance_to_target_m: float
    target_seen: bool
    failure_mode: FailureMode | None
    shortest_path_grid_m: float = math.inf
    """The 8-connected grid length of the same shortest path (what ``l`` was before any-angle)."""
    path_below_shortest: bool = False
    """The executed path is shorter than the shortest one, so eq. 41 caps l / max(l, p) at 1."""
    shortest_path_in_view: bool = True
    """False when no cell near the targets had one in view: the shortest path then ends where only
    the distance criterion holds."""
    categories: tuple[str, ...] = ()
    """Every category the target names (``category`` is the first); one for a category name."""
    target_mapping: str = ""
    """How the target phrase was mapped to ``categories`` (:meth:`TargetMapping.describe`)."""

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        for key in ("shortest_path_m", "shortest_path_grid_m", "distance_to_target_m"):
            if not math.isfinite(out[key]):
                out[key] = None
        out["categories"] = list(self.categories)
        return out


def spl(success: bool, shortest_m: float, executed_m: float) -> float:
    """Success weighted by path length (thesis eq. 41): S * l / max(l, p).

    A start already inside the success region has l = 0; success there scores 1.
    """
    if not success or not math.isfinite(shortest_m):
        return 0.0
    if shortest_m <= 0.0:
        return 1.0
    return shortest_m / max(shortest_m, executed_m)


def distance_to_footprint(xy: tuple[float, float], polygon: tuple[tuple[float, float], ...]) -> float:
    """Euclidean distance from a point to a convex footprint (0 inside)."""
    p = np.asarray(xy, dtype=float)
    poly = np.asarray(polygon, dtype=float)
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12), 0.0, 1.0)
    edge = float(np.min(np.linalg.norm(a + t[:, None] * ab - p, axis=1)))
    cross = ab[:, 0] * (p[1] - a[:, 1]) - ab[:, 1] * (p[0] - a[:, 0])
    inside = bool(np.all(cross >= 0) or np.all(cross <= 0))
    return 0.0 if inside else edge


def as_mapping(target: str | TargetMapping) -> TargetMapping:
    """A category name as the trivial mapping onto itself; a mapping as it is."""
    if isinstance(target, TargetMapping):
        return target
    return TargetMapping(target, (target,), "category", "a category name")


def judge(
    sim: SimCore,
    target: str | TargetMapping,
    prompt: str,
    outcome: str,
    reason: str,
    start_pose: tuple[float, float, float],
    final_pose: tuple[float, float, float],
    path_length_m: float,
    sim_time_s: float,
    max_visible_px: dict[int, int] | None = None,
    min_visible_px: int = MIN_VISIBLE_PX,
) -> QueryJudgement:
    """Score a finished query for ``target`` (a category, or the categories a phrase names) on the
    scene ``sim`` simulates.

    The final frame is rendered from ``final_pose`` with the scene's own camera, so the same judge
    serves the synchronous runner and a search run over Zenoh. ``max_visible_px`` (the largest pixel
    count of each instance during the query) tells "did not see the goal" from "ignored it"; without
    it those failures count as "did not see goal".
    """
    gt = sim.ground_truth
    mapping = as_mapping(target)
    targets = target_instances(sim, mapping.categories)
    ids = [t.id for t in targets]
    final_visible = sim.visible_pixels(ids, final_pose)
    visible_now = {i for i, n in final_visible.items() if n >= min_visible_px}
    x, y, _ = final_pose
    distances = {t.id: distance_to_footprint((x, y), t.footprint_xy) for t in targets}
    declared = outcome == "found"
    success = declared and any(distances[i] <= gt.config.success_distance_m for i in visible_now)
    success_thesis = declared and bool(visible_now)
    region = success_region(sim, mapping.categories)
    _, shortest = any_angle_path(gt, region.mask, (start_pose[0], start_pose[1]))
    seen = any((max_visible_px or {}).get(i, 0) >= min_visible_px for i in ids)
    return QueryJudgement(
        prompt=prompt,
        category=mapping.categories[0],
        outcome=outcome,
        reason=reason,
        success=success,
        success_thesis=success_thesis,
        spl=spl(success, shortest, path_length_m),
        spl_thesis=spl(success_thesis, shortest, path_length_m),
        shortest_path_m=shortest,
        path_length_m=path_length_m,
        sim_time_s=sim_time_s,
        distance_to_target_m=min(distances.values()),
        target_seen=seen,
        failure_mode=None if success else failure_mode(outcome, reason, declared, seen),
        shortest_path_grid_m=gt.geodesic_distance(start_pose[:2], region.mask),
        path_below_shortest=math.isfinite(shortest) and path_length_m < shortest,
        shortest_path_in_view=region.in_view,
        categories=mapping.categories,
        target_mapping=mapping.describe(),
    )


def judge_run(
    run: QueryRun, target: str | TargetMapping, sim: SimCore, min_visible_px: int = MIN_VISIBLE_PX
) -> QueryJudgement:
    """:func:`judge` for a query of the synchronous runner."""
    return judge(
        sim,
        target,
        run.prompt,
        run.status.outcome,
        run.status.reason,
        run.start_pose,
        run.final_pose,
        run.path_length_m,
        run.sim_time_s,
        run.max_visible_px,
        min_visible_px,
    )


def judge_search(result: SearchResult, target: str | TargetMapping, sim: SimCore) -> QueryJudgement:
    """:func:`judge` for a search the coordinator ran live (``search/result``, as ``sage demo`` and
    the live tests see it); the robot's own visibility count is not known there."""
    sx, sy, _ = result.start_pose.position
    fx, fy, _ = result.final_pose.position
    return judge(
        sim,
        target,
        result.prompt,
        result.outcome,
        result.reason,
        (sx, sy, result.start_pose.yaw),
        (fx, fy, result.final_pose.yaw),
        result.path_length_m,
        result.elapsed_s,
    )


def failure_mode(outcome: str, reason: str, declared: bool, seen: bool) -> FailureMode:
    """Why a query failed, in the thesis's categories (section 5.1)."""
    if declared:
        return "stopped_at_wrong_object"
    if outcome == "timeout":
        return "timeout" if seen else "did_not_see_goal"
    if "navigat" in reason.lower():
        return "navigation_failure"
    return "ignored_target" if seen else "did_not_see_goal"

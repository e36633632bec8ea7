"""The ground-truth oracle: the upper bound of every table (DESIGN.md section 7, "baselines").

It uses no perception. For each query it picks, on the true navigable grid, the cell of the success
region (:mod:`.success_region`: near a target, with that target in view) geodesically nearest to the
robot, sends the simulator's own ``navigate_to_pose`` there, and declares the target found when the
base arrives. The navigation stack plans on the robot's SLAM map as for every other policy, so the
executed path can be longer than the geodesic one where unknown space hides walls; SPL is near 1, not
exactly 1."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sage.services.sim.core import SimCore
from sage.services.sim.ground_truth import InstanceInfo

from .judge import as_mapping, distance_to_footprint
from .paths import snap_to_navigable
from .success_region import success_region, target_instances
from .targets import TargetMapping

Pose2D = tuple[float, float, float]


@dataclass(frozen=True)
class PolicyRun:
    """What happened during one query, whatever policy drove (the judge's inputs)."""

    prompt: str
    outcome: str
    reason: str
    start_pose: Pose2D
    final_pose: Pose2D
    path_length_m: float
    sim_time_s: float
    trajectory: list[Pose2D]
    max_visible_px: dict[int, int] | None


NAV_TIMEOUT_MARGIN_S = 10.0


def goal_margin_m(sim: SimCore) -> float:
    """How far inside the success region the oracle aims: the goal tolerance plus two grid cells."""
    return sim.config.navigation.xy_goal_tolerance_m + 2.0 * sim.ground_truth.grid.resolution_m


def oracle_goal(
    sim: SimCore, categories: str | Sequence[str], start_xy: tuple[float, float]
) -> Pose2D | None:
    """The goal pose: the geodesically nearest cell of the success region, facing the nearest target.

    The region is taken ``goal_margin_m`` inside the success distance (the base stops within its
    goal tolerance), or at the full distance when no cell that far inside has a target in view. None
    when no cell is reachable.
    """
    gt = sim.ground_truth
    start = snap_to_navigable(gt, start_xy)
    if start is None:
        return None
    region = success_region(sim, categories, goal_margin_m(sim))
    if not region.in_view:  # e.g. a picture hung high: in view only from the outer part of the region
        region = success_region(sim, categories)
    origin = np.zeros(gt.grid.shape, dtype=bool)
    origin[start] = True
    from_start = np.where(region.mask, gt.distance_field(origin), np.inf)
    best = int(np.argmin(from_start))
    if not np.isfinite(from_start.ravel()[best]):
        return None
    return _facing(gt.grid.cell_center(*divmod(best, gt.grid.cols)), target_instances(sim, categories))


def _facing(xy: tuple[float, float], targets: list[InstanceInfo]) -> Pose2D:
    """A pose at ``xy`` facing the centroid of the target whose footprint is nearest."""
    nearest = min(targets, key=lambda t: distance_to_footprint(xy, t.footprint_xy))
    cx, cy, _ = nearest.centroid_xyz
    return (xy[0], xy[1], math.atan2(cy - xy[1], cx - xy[0]))


def run_oracle_query(
    sim: SimCore, target: str | TargetMapping, time_limit_s: float, step_s: float
) -> PolicyRun:
    """Drive to the nearest point from which the target (a category, or the categories a phrase
    names) counts as found, then declare it found."""
    mapping = as_mapping(target)
    target_instances(sim, mapping.categories)  # refuses a target the scene does not hold
    start_s, start_path = sim.time_s, sim.path_length_m
    start_pose = sim.base_pose()
    first_pose = len(sim.trajectory) - 1
    goal = oracle_goal(sim, mapping.categories, start_pose[:2])
    if goal is None:
        outcome, reason = "not_found", "no reachable success cell (oracle)"
    else:
        # the query's time limit ends the drive, not the navigation action's own timeout
        action = sim.goto(*goal, timeout_s=time_limit_s + NAV_TIMEOUT_MARGIN_S)
        while not sim.action_status(action).done and sim.time_s - start_s < time_limit_s:
            sim.step(step_s)
        status = sim.action_status(action)
        if status.state == "succeeded":
            outcome, reason = "found", "oracle arrived at the nearest success cell in view of the target"
        elif status.done:
            outcome, reason = (
                "not_found",
                f"navigation {status.state}: {status.reason} {status.message}".strip(),
            )
        else:
            sim.cancel(action)
            outcome, reason = "timeout", f"time limit of {time_limit_s:.0f} s reached"
    return PolicyRun(
        prompt=mapping.phrase,
        outcome=outcome,
        reason=reason,
        start_pose=start_pose,
        final_pose=sim.base_pose(),
        path_length_m=sim.path_length_m - start_path,
        sim_time_s=sim.time_s - start_s,
        trajectory=sim.trajectory[first_pose:],
        max_visible_px=None,
    )

"""Configuration of the coordinator core and of its service.

Defaults come from DESIGN.md section 6 (the thesis values); where the thesis gives no number they come
from the thesis author's public implementation, and where neither does they are our choice. Each field's
description says which, and docs/concepts.md lists them next to the equations they feed.
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from sage.common.config import ServiceSettings, StrictModel

from .fleet import FleetConfig

FusionVariant = Literal["detector", "detector+map", "detector+memory", "all"]
"""Which terms of the weighted Noisy-OR (thesis eq. 34) are used; the E4 ablation switches this."""

ValueFusion = Literal["sage", "vlfm"]
"""How a similarity sample enters the value map: thesis eqs. 13 to 15, or VLFM's value_map.py."""

FrontierRanking = Literal["sage", "value", "nearest"]
"""How frontiers are ranked: eqs. 26 to 31 (SAGE), value alone (VLFM), geodesic path cost (nearest)."""


class CameraConfig(StrictModel):
    """The robot's camera as the coordinator sees it: the one source of the HFOV its maps cast with."""

    hfov_deg: float = Field(
        default=79.0,
        gt=0.0,
        le=360.0,
        description="horizontal field of view of the camera the scorer sees through; the exploration and "
        "value maps cast it, and a stack's sim.camera.hfov_deg must agree",
    )


class ExplorationMapConfig(StrictModel):
    """The task's exploration map, ray cast with the camera's field of view from every recorded pose (3.2)."""

    max_range_m: float = Field(
        default=7.0,
        gt=0.0,
        description="how far a recorded pose counts as seen (DESIGN.md 'sight horizon' 7 to 10 m)",
    )
    footprint_radius_m: float = Field(
        default=0.5,
        ge=0.0,
        description="cells this close to a recorded pose count as explored: the camera cannot see the floor "
        "beside the base, but the base has been there (our choice; without it, holes around the robot's own "
        "path become frontiers)",
    )
    pose_min_translation_m: float = Field(
        default=0.05, ge=0.0, description="a pose is recorded once the base moved this far since the last one"
    )
    pose_min_rotation_deg: float = Field(
        default=5.0, ge=0.0, description="... or turned this far; keeps the recorded set small at 10 Hz poses"
    )


class FrontierConfig(StrictModel):
    """Frontier extraction, clustering and scoring (thesis algorithms 1 to 3)."""

    min_cluster_cells: int = Field(default=5, ge=1, description="N_min of algorithm 1")
    max_cluster_cells: int = Field(default=500, ge=1, description="N_max of algorithm 1")
    match_distance_m: float = Field(
        default=0.5, gt=0.0, description="d_match for keeping frontier ids over time"
    )
    value_query_radius_m: float = Field(
        default=0.3, gt=0.0, description="r of algorithm 2 (max-pooling radius)"
    )
    score_floor: float = Field(
        default=0.02,
        ge=0.0,
        le=1.0,
        description="lower bound of a frontier's score before eq. 31 (author's implementation), so that "
        "proximity still ranks frontiers when the value map is empty or the scorer is down",
    )
    value_pooling: Literal["max", "median"] = Field(
        default="max",
        description="how the value map is pooled within value_query_radius_m of a frontier: 'max' "
        "(algorithm 2) or 'median' of the cells with a value above 0 (VLFM's sort_waypoints)",
    )
    ranking: FrontierRanking = Field(
        default="sage",
        description="'sage': eqs. 26 to 31 (score floor, proximity, costmap, beta); 'value': the pooled "
        "value alone, highest first (VLFM); 'nearest': shortest path on the inflated map from the robot, "
        "nearest first (classic frontier exploration)",
    )

    @model_validator(mode="after")
    def _sizes_ordered(self) -> FrontierConfig:
        if self.min_cluster_cells > self.max_cluster_cells:
            raise ValueError(
                f"min_cluster_cells ({self.min_cluster_cells}) must not exceed "
                f"max_cluster_cells ({self.max_cluster_cells})"
            )
        return self


class ValueMapConfig(StrictModel):
    """The semantic value map (thesis algorithm 4, eqs. 13 to 15), cast with the camera's field of view."""

    max_range_m: float = Field(default=10.0, gt=0.0, description="cells farther than this are not updated")
    angular_sigma_fraction_of_fov: float = Field(
        default=0.125,
        gt=0.0,
        description="sigma of eq. 13 = camera.hfov_deg * this; 0.125 is the author's (hfov / 2) / 4",
    )
    update_gain: float = Field(
        default=0.01, gt=0.0, le=1.0, description="alpha of eq. 14 (DESIGN.md: to be tuned)"
    )
    decay: float = Field(
        default=0.999,
        gt=0.0,
        le=1.0,
        description="lambda of eq. 15; 1.0 is used while observing (spinning in place)",
    )
    decay_min_translation_m: float = Field(
        default=0.05, ge=0.0, description="delta_move of algorithm 4: one decay step per this much travel"
    )
    fusion: ValueFusion = Field(
        default="sage",
        description="'sage': eqs. 13 to 15 (Gaussian angular confidence, gain alpha, decayed max "
        "confidence); 'vlfm': VLFM's value map (cos^2 confidence over the FOV, confidence-weighted "
        "average of stored and new value, no decay; the gain, sigma and decay fields are then unused)",
    )
    vlfm_use_max_confidence: bool = Field(
        default=False,
        description="with fusion 'vlfm': VLFM's use_max_confidence switch (its experiments' default "
        "false): a cell takes the new value and confidence where the new confidence is higher, instead "
        "of the weighted average",
    )


class RelevanceMapConfig(StrictModel):
    """One relevance map (thesis section 3.5, eq. 39 times the angular term of eq. 13)."""

    sector_fov_deg: float = Field(
        default=70.0,
        gt=0.0,
        le=360.0,
        description="width of the sector that accumulates relevance (thesis: 70 degrees); a parameter of the "
        "method, not the camera's field of view (camera.hfov_deg)",
    )
    max_range_m: float = Field(gt=0.0, description="cells farther than this accumulate nothing")
    radial_sigma_fraction_of_range: float = Field(
        gt=0.0, description="sigma_r of eq. 39 = max_range_m * this"
    )
    angular_sigma_fraction_of_fov: float = Field(
        gt=0.0, description="sigma_theta of eq. 13 = sector_fov_deg * this (author's implementation)"
    )
    increment: float = Field(gt=0.0, description="relevance added per update at full weight")
    decay: float = Field(gt=0.0, le=1.0, description="factor applied to the whole map per update")
    update_rate_hz: float = Field(
        default=10.0,
        gt=0.0,
        description="updates per second of sim time, so increments do not depend on tick rate",
    )
    suppress_threshold: float = Field(
        default=1.0, gt=0.0, description="a node whose relevance is at or above this is suppressed"
    )
    max_value: float = Field(
        default=2.0,
        gt=0.0,
        description="relevance is clamped here so that decay can release a region in bounded time",
    )
    query_radius_m: float = Field(
        default=0.5,
        ge=0.0,
        description="a node's relevance is the maximum within this radius (object centroids "
        "often sit inside an occupied footprint that rays never enter)",
    )
    exempt_min_score: float | None = Field(
        default=None,
        ge=0.0,
        le=1.0,
        description="nodes whose own score is at or above this are never suppressed",
    )
    suppress: bool = Field(
        default=True,
        description="false: the map still accumulates (status, pictures) but withholds no node, as in "
        "methods without relevance filtering (the VLFM, SAGE-without-memory and nearest-frontier baselines)",
    )

    @model_validator(mode="after")
    def _threshold_below_clamp(self) -> RelevanceMapConfig:
        if self.max_value < self.suppress_threshold:
            raise ValueError(
                f"max_value ({self.max_value}) must be at least suppress_threshold ({self.suppress_threshold}), "
                "or no node could ever be suppressed"
            )
        return self


class RelevanceConfig(StrictModel):
    """The three relevance maps of thesis section 3.5 (values: DESIGN.md section 6 and the author's code)."""

    exploration: RelevanceMapConfig = Field(
        default_factory=lambda: RelevanceMapConfig(
            max_range_m=3.0,
            radial_sigma_fraction_of_range=0.2,
            angular_sigma_fraction_of_fov=0.1,
            increment=0.5,
            decay=1.0,
        )
    )
    memory: RelevanceMapConfig = Field(
        default_factory=lambda: RelevanceMapConfig(
            max_range_m=3.5,
            radial_sigma_fraction_of_range=0.5,
            angular_sigma_fraction_of_fov=0.2,
            increment=0.03,
            decay=0.999,
        )
    )
    detection: RelevanceMapConfig = Field(
        default_factory=lambda: RelevanceMapConfig(
            max_range_m=3.5,
            radial_sigma_fraction_of_range=0.5,
            angular_sigma_fraction_of_fov=0.1,
            increment=0.015,
            decay=0.999,
            exempt_min_score=0.8,
        )
    )


class CostmapConfig(StrictModel):
    """The costmap c_j behind w_cost (eqs. 28 to 30): a Nav2 inflation layer over the coordinator's SLAM map.

    It ranks goals only; the navigator plans with its own costs (the simulator's are
    ``sim.navigation.path_cost_*``, a different quantity: docs/concepts.md, "Traversal cost").
    """

    inflation_radius_m: float = Field(
        default=0.55, gt=0.0, description="cost is 0 this far from an obstacle (Nav2 inflation layer default)"
    )
    cost_scaling_factor_per_m: float = Field(
        default=3.0,
        gt=0.0,
        description="decay rate of the cost beyond the robot radius (Nav2's cost_scaling_factor default)",
    )


class FusionConfig(StrictModel):
    """Exploration-memory weighting (eqs. 26 to 32) and multi-source detection fusion (eqs. 33 to 38)."""

    variant: FusionVariant = Field(default="all", description="Noisy-OR terms used (E4 ablation)")
    beta: float = Field(default=0.6, ge=0.0, le=1.0, description="exploration weight beta of eqs. 31, 32")
    alpha_prox: float = Field(default=0.2, ge=0.0, description="alpha_prox of eq. 27")
    r_prox_m: float = Field(default=5.0, gt=0.0, description="r_prox of eq. 27")
    r_cost_m: float = Field(default=0.5, gt=0.0, description="r_cost of eq. 28")
    sigma_cost_m: float = Field(
        default=0.25, gt=0.0, description="sigma_c of eq. 29 (author's code: r_cost / 2)"
    )
    lambda_cost: float = Field(default=1.0, ge=0.0, description="lambda_cost of eq. 30")
    min_cost_weight: float = Field(default=0.3, ge=0.0, le=1.0, description="floor of eq. 30")
    lambda_det: float = Field(default=1.0, ge=0.0, le=1.0, description="lambda_det of eq. 34")
    lambda_map: float = Field(default=1.0, ge=0.0, le=1.0, description="lambda_map of eq. 34")
    lambda_mem: float = Field(default=1.0, ge=0.0, le=1.0, description="lambda_mem of eq. 34")
    r_value_m: float = Field(default=1.0, gt=0.0, description="r_v of eq. 35 (author's code)")
    sigma_mem_m: float = Field(default=0.5, gt=0.0, description="sigma_m of eq. 37")
    memory_cutoff_sigmas: float = Field(
        default=3.0,
        gt=0.0,
        description="eq. 37 sums over memory nodes within this many sigma_m of the detection",
    )


class DetectionConfig(StrictModel):
    """Detection tracks and the two-stage confirmation of the behavior tree (thesis 3.6, 5.4)."""

    soft_threshold: float = Field(default=0.6, ge=0.0, le=1.0, description="candidate threshold on s_fused")
    hard_threshold: float = Field(
        default=0.8, ge=0.0, le=1.0, description="confirmation threshold on s_fused"
    )
    sustained_s: float = Field(default=1.0, ge=0.0, description="a candidate must stay above soft this long")
    max_gap_s: float = Field(
        default=1.0,
        gt=0.0,
        description="a track not observed for this long is no longer 'currently detected'",
    )
    match_radius_m: float = Field(
        default=0.5, gt=0.0, description="observations this close join the same track"
    )
    verify_timeout_s: float = Field(
        default=2.0, gt=0.0, description="time after realignment to receive a detection at the hard threshold"
    )
    verify_radius_m: float = Field(
        default=1.0, gt=0.0, description="verifying observations must lie this close"
    )
    max_attempts: int = Field(
        default=2,
        ge=1,
        description="approach attempts per track; a rejected track needs s_fused >= hard to retry",
    )
    verification: bool = Field(
        default=True,
        description="two-stage confirmation (thesis 5.4): after the approach, a fresh detection at the "
        "hard threshold; false: declared found on arrival, single-stage as in VLFM",
    )
    max_tracks: int = Field(
        default=1000,
        ge=1,
        description="past this many tracks in a task the weakest dormant, never-approached ones are "
        "dropped (docs/concepts.md, 'Detection tracks'); the only track rule that can change a decision",
    )

    @model_validator(mode="after")
    def _thresholds_ordered(self) -> DetectionConfig:
        if self.soft_threshold > self.hard_threshold:
            raise ValueError(
                f"soft_threshold ({self.soft_threshold}) must not exceed hard_threshold ({self.hard_threshold})"
            )
        return self


class BehaviorConfig(StrictModel):
    """Behavior tree leaves (thesis section 3.6, appendix A)."""

    approach_min_distance_m: float = Field(
        default=0.5, ge=0.0, description="ApproachPoseAdjustor ring, inner"
    )
    approach_max_distance_m: float = Field(
        default=0.8,
        gt=0.0,
        description="ApproachPoseAdjustor ring, outer: the success radius (1.0 m) less the navigation goal "
        "tolerance (0.15 m) and a margin, so that arriving anywhere in the ring counts (our choice)",
    )
    approach_los_ignore_m: float = Field(
        default=0.4,
        ge=0.0,
        description="line-of-sight checks ignore this much next to an object (its own footprint)",
    )
    exploration_approach_radius_m: float = Field(
        default=1.5,
        gt=0.0,
        description="a frontier goal moves at most this far to a safe cell (author's code)",
    )
    realign_tolerance_rad: float = Field(
        default=0.1, ge=0.0, description="no realignment spin below this error"
    )
    observe_half_range_rad: float = Field(
        default=0.523, ge=0.0, description="observation spin covers at least +-this"
    )
    sight_horizon_m: float = Field(
        default=7.0, gt=0.0, description="unobserved nodes this close are observed by spinning"
    )
    spin_min_travel_m: float = Field(
        default=1.0,
        ge=0.0,
        description="no new observation spin until the base moved this far (author's code)",
    )
    max_spin_step_rad: float = Field(
        default=2.0 * math.pi / 3.0,
        gt=0.0,
        le=math.pi,
        description="long spins are split into steps no larger than this, so no step is ambiguous",
    )
    blacklist_radius_m: float = Field(
        default=0.5, gt=0.0, description="nodes near a goal already reached or failed are not chosen again"
    )
    no_nodes_grace_s: float = Field(
        default=2.0,
        ge=0.0,
        description="'no frontiers and no memory nodes' must hold this long to end a task",
    )
    goto_timeout_s: float = Field(
        default=120.0, gt=0.0, description="a goto without a reply counts as failed"
    )
    spin_timeout_s: float = Field(default=30.0, gt=0.0, description="a spin without a reply counts as failed")
    nav_goto_timeout_s: float = Field(
        default=60.0,
        gt=0.0,
        le=3600.0,
        description="time limit the navigation is given for one goal (sent with the request; its reply "
        "then says timeout); below goto_timeout_s so the navigation, not the core, ends a slow goal",
    )
    nav_spin_timeout_s: float = Field(
        default=20.0, gt=0.0, le=3600.0, description="time limit the navigation is given for one spin"
    )
    replan_period_s: float = Field(
        default=1.0, gt=0.0, description="how often a running exploration goal is reviewed"
    )
    switch_hysteresis: float = Field(
        default=0.25,
        ge=0.0,
        description="switch exploration goal only for a node scoring this much (relative) more",
    )
    memory_query_period_s: float = Field(
        default=2.0, gt=0.0, description="period of memory queries during a task"
    )
    top_k: int = Field(default=10, ge=1, description="memory retrieval top-k (DESIGN.md section 6)")
    default_time_limit_s: float = Field(
        default=300.0, gt=0.0, description="time limit when a task names none"
    )

    @model_validator(mode="after")
    def _ring_ordered(self) -> BehaviorConfig:
        if self.approach_min_distance_m >= self.approach_max_distance_m:
            raise ValueError(
                f"approach_min_distance_m ({self.approach_min_distance_m}) must be below "
                f"approach_max_distance_m ({self.approach_max_distance_m})"
            )
        return self


class CoordinatorConfig(StrictModel):
    """Everything the coordinator core needs; every number has its unit in its name.

    ``tick_rate_hz`` is here, not in the service settings, because it shapes the core's decisions
    (how often the tree reviews its goal) and the synchronous runner must tick at the same rate as the
    service. The service's own settings (status rate, request timeouts, Zenoh) live in
    :class:`CoordinatorServiceConfig`, which holds this model as ``coordinator``.
    """

    tick_rate_hz: float = Field(default=5.0, gt=0.0, le=100.0, description="behavior-tree ticks per second")

    robot_radius_m: float = Field(
        default=0.18,
        gt=0.0,
        description="base radius (DESIGN.md section 5.4), the one the inflated map, costmap and approach "
        "poses use; a stack's sim.base.radius_m must agree",
    )
    safety_margin_m: float = Field(
        default=0.07,
        ge=0.0,
        description="added to the radius for the inflated map and approach poses (0.25 m total)",
    )
    camera: CameraConfig = Field(default_factory=CameraConfig)
    exploration_map: ExplorationMapConfig = Field(default_factory=ExplorationMapConfig)
    frontiers: FrontierConfig = Field(default_factory=FrontierConfig)
    value_map: ValueMapConfig = Field(default_factory=ValueMapConfig)
    relevance: RelevanceConfig = Field(default_factory=RelevanceConfig)
    costmap: CostmapConfig = Field(default_factory=CostmapConfig)
    fusion: FusionConfig = Field(default_factory=FusionConfig)
    detection: DetectionConfig = Field(default_factory=DetectionConfig)
    behavior: BehaviorConfig = Field(default_factory=BehaviorConfig)
    fleet: FleetConfig = Field(default_factory=FleetConfig)

    @property
    def clearance_m(self) -> float:
        """Distance a goal cell keeps from the nearest obstacle: robot radius plus safety margin."""
        return self.robot_radius_m + self.safety_margin_m


class CoordinatorServiceConfig(ServiceSettings):
    """The coordinator core's parameters plus the service's status rate and request timeouts."""

    coordinator: CoordinatorConfig = Field(default_factory=CoordinatorConfig)
    status_rate_hz: float = Field(
        default=2.0, gt=0.0, le=100.0, description="search/status publications per second"
    )
    maps_rate_hz: float = Field(
        default=1.0,
        ge=0.0,
        le=10.0,
        description="search/map and search/nodes publications per second while a search runs, for "
        "viewers (the ROS 2 bridge's value map and markers); 0: off",
    )
    nav_wall_factor: float = Field(
        default=4.0,
        ge=1.0,
        le=100.0,
        description="a nav request waits this many times its sim-time timeout in wall seconds, plus 10 s "
        "(a paced simulator runs slower than real time; the sim itself ends the action on its timeout)",
    )
    memory_timeout_s: float = Field(default=5.0, gt=0.0)
    result_settle_s: float = Field(
        default=2.0,
        ge=0.0,
        le=60.0,
        description="wall seconds a finished search waits for its cancelled navigation to report the path "
        "it drove before the result is written without it",
    )

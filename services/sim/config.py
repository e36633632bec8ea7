"""Configuration of the built-in simulator (DESIGN.md section 5).

Every number the simulator uses lives here, with its unit in the field name. Defaults follow Habitat's
ObjectNav camera (79 degree HFOV, 0.88 m above the floor), a Carter-like differential-drive base and
Nav2's navigate_to_pose behaviour (tolerances, inflation, timeouts).
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from sage.common.config import RobotId, StrictModel

Pose2D = tuple[float, float, float]
RendererName = Literal["raycast", "raster"]
"""The camera backends (docs/simulator.md, "Camera backends")."""


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


def _f(default: float, description: str, **limits: Any) -> Any:
    """A float field with its default, description and bounds (keeps the tables below readable)."""
    return Field(default=default, description=description, **limits)


class CameraConfig(_Section):
    """Pinhole RGB-D camera on the base, looking horizontally along the base heading."""

    width_px: int = Field(default=320, gt=0, le=4096, description="image width")
    height_px: int = Field(default=240, gt=0, le=4096, description="image height")
    hfov_deg: float = _f(79.0, "horizontal field of view (square pixels)", gt=1.0, lt=179.0)
    mount_height_m: float = _f(0.88, "optical centre above the floor", gt=0.0, le=3.0)
    forward_offset_m: float = _f(0.0, "optical centre ahead of the base centre", ge=-1.0, le=1.0)
    max_depth_m: float = _f(10.0, "depth beyond reads 0 (no return)", gt=0.0, le=100.0)
    depth_noise_std_at_1m_m: float = _f(
        0.0, "Gaussian depth noise std at 1 m, growing with depth squared", ge=0.0, le=0.5
    )
    rate_hz: float = _f(10.0, "frames per second of sim time that drivers render", gt=0.0, le=1000.0)


class LidarConfig(_Section):
    """Planar 2D lidar on the base (the SLAM sensor)."""

    num_beams: int = Field(default=360, ge=8, le=8192, description="beams over 360 degrees")
    max_range_m: float = _f(10.0, "longest return", gt=0.1, le=100.0)
    mount_height_m: float = _f(0.25, "scan plane above the floor", gt=0.0, le=3.0)
    range_noise_std_m: float = _f(0.0, "Gaussian range noise", ge=0.0, le=0.5)


class MappingConfig(_Section):
    """Log-odds occupancy mapper fed by the lidar: the robot's "SLAM map"."""

    resolution_m: float = _f(0.05, "cell size of the SLAM map", gt=0.005, le=1.0)
    rate_hz: float = _f(
        2.0, "scans integrated per second of sim time; 0: only update_map()", ge=0.0, le=100.0
    )
    margin_m: float = _f(1.0, "map extent beyond the scene bounds", ge=0.0, le=20.0)
    log_odds_hit: float = _f(0.85, "added to the cell of a return", gt=0.0, le=10.0)
    log_odds_miss: float = _f(-0.4, "added to cells a beam passes through", lt=0.0, ge=-10.0)
    log_odds_min: float = _f(-2.0, "clamp: how sure a cell can be of being free", lt=0.0)
    log_odds_max: float = _f(3.5, "clamp: how sure a cell can be of being occupied", gt=0.0)
    occupied_above_p: float = _f(0.65, "occupancy probability above which a cell reads 100", gt=0.5, lt=1.0)
    free_below_p: float = _f(0.45, "occupancy probability below which a cell reads 0", gt=0.0, lt=0.5)
    pose_noise_std_m: float = _f(0.0, "position noise of the pose each scan is put at", ge=0.0, le=1.0)
    pose_noise_std_rad: float = _f(0.0, "heading noise of the pose each scan is put at", ge=0.0, le=1.0)

    @property
    def publish_rate_hz(self) -> float:
        """How often the map goes out (sim time): the scan rate, but at least 0.5 Hz so a map that is
        only updated by hand still reaches its consumers."""
        return max(self.rate_hz, 0.5)

    @model_validator(mode="after")
    def _within_clamp(self) -> MappingConfig:
        if self.log_odds_miss < self.log_odds_min or self.log_odds_hit > self.log_odds_max:
            raise ValueError("log_odds_hit and log_odds_miss must lie within [log_odds_min, log_odds_max]")
        return self


class BaseConfig(_Section):
    """Differential-drive base: a disc of ``radius_m`` up to ``body_height_m`` for collisions."""

    radius_m: float = _f(0.18, "radius of the base's disc", gt=0.01, le=2.0)
    body_height_m: float = _f(1.0, "geometry below this height collides with the base", gt=0.1, le=3.0)
    ground_clearance_m: float = _f(
        0.03, "geometry entirely below this height (rugs, mats, thresholds) is driven over", ge=0.0, le=0.1
    )
    max_linear_speed_mps: float = _f(0.5, "forward speed limit", gt=0.0, le=5.0)
    max_angular_speed_radps: float = _f(1.5, "turn rate limit", gt=0.0, le=10.0)
    control_period_s: float = _f(0.05, "longest integration and collision-check sub-step", gt=0.0, le=1.0)


class NavigationConfig(_Section):
    """navigate_to_pose and spin: planner, costmap and controller parameters (Nav2-like).

    The planner's path cost (``path_cost_*``) is the simulated navigator's own; the coordinator's
    ``costmap`` that ranks goals is a different quantity (docs/concepts.md, "Traversal cost").
    """

    lethal_padding_m: float = _f(0.05, "added to the base radius for the lethal zone", ge=0.0, le=1.0)
    path_cost_radius_m: float = _f(
        0.55, "clearance beyond which a cell costs what free space costs", gt=0.0, le=5.0
    )
    path_cost_decay_per_m: float = _f(
        6.0, "exponential decay rate of the extra cost per metre near obstacles", gt=0.0, le=100.0
    )
    path_cost_weight: float = _f(
        6.0, "extra cost per metre right at the lethal zone, relative to free space", ge=0.0, le=1000.0
    )
    unknown_traversable: bool = Field(
        default=True, description="plan through unknown cells (Nav2 allow_unknown) at unknown_cost"
    )
    unknown_cost: float = _f(2.0, "cost per metre of unknown cells relative to free ones", ge=1.0, le=1000.0)
    planner_goal_tolerance_m: float = _f(
        0.5, "a goal in an obstacle moves to the nearest reachable cell this close", ge=0.0, le=5.0
    )
    xy_goal_tolerance_m: float = _f(0.15, "goal reached when the base is this close", gt=0.0, le=5.0)
    yaw_goal_tolerance_rad: float = _f(0.1, "goal yaw reached within this", gt=0.0, le=3.1416)
    lookahead_m: float = _f(0.4, "distance of the point the controller steers at", gt=0.0, le=5.0)
    rotate_in_place_above_rad: float = _f(
        0.7, "turn in place when the heading error exceeds this", gt=0.0, le=3.1416
    )
    heading_gain_per_s: float = _f(2.5, "turn rate per radian of heading error", gt=0.0, le=100.0)
    slowdown_distance_m: float = _f(
        0.5, "speed falls linearly within this distance of the goal", gt=0.0, le=5.0
    )
    replan_period_s: float = _f(
        5.0, "replan on a changed map at most this often (a blocked path replans at once)", gt=0.0, le=60.0
    )
    blocked_timeout_s: float = _f(
        3.0, "fail 'blocked' after the base could not move for this long", gt=0.0, le=60.0
    )
    default_goto_timeout_s: float = _f(60.0, "goto timeout when the request gives none", gt=0.0, le=3600.0)
    default_spin_timeout_s: float = _f(20.0, "spin timeout when the request gives none", gt=0.0, le=3600.0)

    @model_validator(mode="after")
    def _radius_order(self) -> NavigationConfig:
        if self.path_cost_radius_m <= self.lethal_padding_m:
            raise ValueError("path_cost_radius_m must exceed lethal_padding_m")
        return self


class GroundTruthConfig(_Section):
    """Navigable grid for evaluation: true geometry inflated by the base radius."""

    resolution_m: float = _f(0.05, "cell size of the ground-truth grid", gt=0.005, le=1.0)
    success_distance_m: float = _f(
        1.0, "success: the base this close to the target's footprint", gt=0.0, le=10.0
    )
    margin_m: float = _f(1.0, "grid extent beyond the scene bounds", ge=0.0, le=20.0)
    walkable_categories: tuple[str, ...] = Field(
        default=("rug",),
        description="floor coverings: the base drives over objects of these categories (they are still "
        "rendered, seen and searchable, never obstacles)",
    )


MAX_FLEET_ROBOTS = 16
"""The most robots one simulator serves (``sage up --robots`` starts at most this many)."""


class FleetConfig(StrictModel):
    """Several robots in one simulated home (:mod:`.fleet`): who they are, where they start, how the
    others see them. With no robots listed the simulator serves its ``robot_id`` alone, as before."""

    model_config = ConfigDict(allow_inf_nan=False)

    robots: list[RobotId] = Field(
        default_factory=list,
        max_length=MAX_FLEET_ROBOTS,
        description="robot ids one simulator serves, each on its own sage/<id>/... keys; empty: robot_id alone",
    )
    start_poses: dict[str, Pose2D] = Field(
        default_factory=dict,
        description="per robot id: (x_m, y_m, yaw_rad) at reset; robots not listed: seeded random",
    )
    start_separation_m: float = _f(
        1.0, "least distance between the seeded start poses of two robots", gt=0.0, le=20.0
    )
    start_within_m: float | None = Field(
        default=None,
        gt=0.0,
        le=100.0,
        description="seeded start poses of the robots after the first lie at most this far along a "
        "navigable path from the first robot's (one start region); null: anywhere in the home",
    )
    body_height_m: float = _f(
        1.0, "height of the upright cylinder (the base's radius) that other robots see", gt=0.05, le=3.0
    )
    body_color_rgb: tuple[float, float, float] = Field(
        default=(0.25, 0.25, 0.28), description="its colour in other robots' cameras (linear RGB in [0, 1])"
    )

    @model_validator(mode="after")
    def _consistent(self) -> FleetConfig:
        duplicates = sorted({r for r in self.robots if self.robots.count(r) > 1})
        if duplicates:
            raise ValueError(f"fleet.robots lists {', '.join(duplicates)} more than once")
        unknown = sorted(set(self.start_poses) - set(self.robots))
        if unknown:
            raise ValueError(
                f"fleet.start_poses names {', '.join(unknown)}, not in fleet.robots "
                f"({', '.join(self.robots) or 'empty'})"
            )
        if not all(0.0 <= c <= 1.0 for c in self.body_color_rgb):
            raise ValueError(f"fleet.body_color_rgb is linear RGB in [0, 1], got {self.body_color_rgb}")
        return self


class SimConfig(StrictModel):
    """Everything :class:`~sage.services.sim.core.SimCore` needs besides the scene and the seed.

    The service's own settings (scene source, seeds, publish rates) wrap this in the adapter's config.
    """

    model_config = ConfigDict(allow_inf_nan=False)

    camera: CameraConfig = Field(default_factory=CameraConfig, description="RGB-D camera")
    lidar: LidarConfig = Field(default_factory=LidarConfig, description="2D lidar")
    mapping: MappingConfig = Field(default_factory=MappingConfig, description="log-odds SLAM map")
    base: BaseConfig = Field(default_factory=BaseConfig, description="differential-drive base")
    navigation: NavigationConfig = Field(default_factory=NavigationConfig, description="goto and spin")
    ground_truth: GroundTruthConfig = Field(default_factory=GroundTruthConfig, description="evaluation grid")
    start_pose: Pose2D | None = Field(
        default=None, description="(x_m, y_m, yaw_rad) at reset; null: seeded random"
    )
    raycast_threads: int = Field(
        default=1,
        ge=0,
        le=256,
        description="threads of Open3D's ray casting and of the raster renderer; 0: all cores (fastest "
        "alone, wasteful beside other services)",
    )
    renderer: RendererName = Field(
        default="raycast",
        description="camera backend: raycast (Open3D, the reference) or raster (OpenGL on the CPU through "
        "Mesa's llvmpipe; the same images within the parity bounds of docs/simulator.md, several times faster)",
    )

"""The simulator core: one scene, one robot, stepped on sim time (DESIGN.md section 5).

:class:`SimCore` is what both the Zenoh adapter and the synchronous runner drive. It owns the robot's
log-odds mapper, navigation actions, pose and random streams, and works in a
:class:`~sage.services.sim.world.SimWorld`: the ray caster (built once per scene), the camera (ray cast
or rasterised: ``config.renderer``), the lidar and the ground truth, which the robots of a fleet share
(:mod:`.fleet`). It reads no clock: time advances only through :meth:`SimCore.step`.

Per step the running action (goto or spin) produces velocity commands that move the base in
sub-steps of at most ``base.control_period_s``; every sub-step is checked against the true geometry.
A base that grazes an obstacle slides along it (the motion loses its component into the obstacle, as
in a physics engine); one that runs into it head-on does not move (it may still turn). Either way the
navigator hears where it bumped. The lidar is scanned into the map at
``mapping.rate_hz`` of sim time (and once at reset), so navigation always works on the robot's own
map. Rendering is on demand: drivers call :meth:`SimCore.render_rgbd` at the camera rate they want.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from sage.common.geometry.frames import wrap_angle
from sage.common.geometry.grid import GridGeometry
from sage.common.scene import MeshData, Scene
from sage.common.sim_truth import SimTruth
from sage.services.sim.config import SimConfig
from sage.services.sim.ground_truth import GroundTruth, visible_pixels
from sage.services.sim.lidar import Lidar2D
from sage.services.sim.mapping import LogOddsMapper
from sage.services.sim.navgrid import components
from sage.services.sim.navigation import ActionStatus, Navigator
from sage.services.sim.raycast import SceneRaycaster
from sage.services.sim.render import CameraRenderer, RenderedImages, camera_pose
from sage.services.sim.world import Neighbours, SimWorld

log = logging.getLogger(__name__)

Pose2D = tuple[float, float, float]
MAX_SPIN_RAD = 4.0 * math.pi


def slide_along(
    start: tuple[float, float], end: tuple[float, float], contact: tuple[float, float]
) -> tuple[float, float]:
    """Where a move from ``start`` to ``end`` ends once it loses its component toward ``contact``."""
    nx, ny = contact[0] - start[0], contact[1] - start[1]
    norm = math.hypot(nx, ny)
    mx, my = end[0] - start[0], end[1] - start[1]
    if norm < 1e-9:
        return start
    nx, ny = nx / norm, ny / norm
    into = max(0.0, mx * nx + my * ny)
    return start[0] + mx - into * nx, start[1] + my - into * ny


@dataclass(frozen=True)
class RGBDObservation:
    """One rendered frame with its camera model, pose and the simulator's ground-truth labels."""

    rgb: np.ndarray
    depth: np.ndarray
    instance_ids: np.ndarray
    K: np.ndarray
    T_map_cam: np.ndarray
    stamp_s: float
    room_type: str
    categories: dict[int, str] = field(default_factory=dict)
    pixels: dict[int, int] = field(default_factory=dict)
    """Pixels of each visible instance (the same keys as ``categories``)."""

    def truth(self) -> SimTruth:
        """The frame's labels in the shared :class:`~sage.common.sim_truth.SimTruth` form."""
        return SimTruth(instance_ids=self.instance_ids, categories=self.categories, room_type=self.room_type)


@dataclass(frozen=True)
class OccupancyGridData:
    """The SLAM map: int8 HxW (-1 unknown, 0 free, 100 occupied) on a grid from ``origin_xy``."""

    grid: np.ndarray
    resolution_m: float
    origin_xy: tuple[float, float]
    stamp_s: float


def _number(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValueError(f"{name} must be a number, got {type(value).__name__} {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {number}")
    return number


def substeps(dt_s: float, control_period_s: float) -> tuple[float, int]:
    """``dt_s`` checked, and how many equal sub-steps of at most ``control_period_s`` it takes."""
    dt = _number("dt_s", dt_s)
    if dt < 0.0:
        raise ValueError(f"dt_s must not be negative, got {dt}")
    return dt, max(1, math.ceil(dt / control_period_s - 1e-9)) if dt > 0 else 0


def _timeout(value: object, default_s: float) -> float:
    if value is None:
        return default_s
    timeout = _number("timeout_s", value)
    if timeout <= 0.0:
        raise ValueError(f"timeout_s must be positive, got {timeout}")
    return timeout


class SimCore:
    """The built-in simulator, deterministic for a scene, a config and a seed."""

    def __init__(
        self,
        scene: Scene,
        config: SimConfig,
        seed: int,
        meshes: Mapping[str, MeshData] | None = None,
        *,
        world: SimWorld | None = None,
        robot_index: int = 0,
    ) -> None:
        """``world`` and ``robot_index`` are a fleet's (:class:`~sage.services.sim.fleet.SimFleet`):
        robot ``i > 0`` draws its random streams from the seed ``(seed, i)``, robot 0 from ``seed``, and
        a robot given a world is placed and scanned by its fleet, not reset here."""
        if not isinstance(scene, Scene) or not isinstance(config, SimConfig):
            raise ValueError("SimCore needs a Scene and a SimConfig")
        if world is not None and world.scene is not scene:
            raise ValueError("a SimCore's world must be of its scene")
        self.config = config
        self.seed = int(seed)
        self.world = world if world is not None else SimWorld.build(scene, config, meshes)
        self.neighbours: Neighbours | None = None
        lo, hi = scene.bounds_xy()
        self.map_grid = GridGeometry.covering(lo, hi, config.mapping.resolution_m, config.mapping.margin_m)
        self.mapper = LogOddsMapper(self.map_grid, config.mapping)
        entropy = self.seed if robot_index == 0 else [self.seed, int(robot_index)]
        start, self._depth_rng, self._lidar_rng, self._pose_rng = (
            np.random.default_rng(s) for s in np.random.SeedSequence(entropy).spawn(4)
        )
        self._start_rng = start
        self._navigator = self._new_navigator()
        self._pose: Pose2D = (0.0, 0.0, 0.0)
        self._time_s = 0.0
        self._path_length_m = 0.0
        self._trajectory: list[Pose2D] = []
        self._next_scan_s = math.inf
        if world is None:
            self.reset()

    @property
    def scene(self) -> Scene:
        return self.world.scene

    @property
    def meshes(self) -> Mapping[str, MeshData] | None:
        return self.world.meshes

    @property
    def raycaster(self) -> SceneRaycaster:
        return self.world.raycaster

    @property
    def renderer(self) -> CameraRenderer:
        return self.world.renderer

    @property
    def lidar(self) -> Lidar2D:
        return self.world.lidar

    @property
    def ground_truth(self) -> GroundTruth:
        return self.world.ground_truth

    # -- state ---------------------------------------------------------------------------------

    def reset(self, start_pose: Pose2D | None = None) -> None:
        """Start over: time 0, empty map, no action, base at ``start_pose``, the configured one or a
        seeded random navigable pose; then one lidar scan so the map is not blank. A robot of a fleet
        starts over with its fleet (:meth:`SimFleet.reset <sage.services.sim.fleet.SimFleet.reset>`)."""
        if self.neighbours is not None:
            raise ValueError("this robot shares its world with a fleet: start over with SimFleet.reset")
        pose = start_pose if start_pose is not None else self.config.start_pose
        self.place(self.random_pose() if pose is None else self.checked_pose(pose))
        self.update_map()

    def checked_pose(self, pose: Sequence[float]) -> Pose2D:
        """``pose`` as ``(x, y, yaw)`` with the yaw wrapped; ValueError unless the base fits there."""
        if len(pose) != 3:
            raise ValueError(f"a start pose is (x_m, y_m, yaw_rad), got {pose!r}")
        x, y, yaw = (_number(n, v) for n, v in zip(("x", "y", "yaw"), pose, strict=True))
        if self.ground_truth.collides(x, y):
            raise ValueError(
                f"start pose ({x:.2f}, {y:.2f}) puts the base inside an obstacle or outside the rooms"
            )
        return (x, y, wrap_angle(yaw))

    def place(self, pose: Pose2D) -> None:
        """Start over at ``pose`` (checked): time 0, empty map, no action, and no scan yet (a fleet
        scans once every robot stands)."""
        self._pose = pose
        self._time_s = 0.0
        self._path_length_m = 0.0
        self._trajectory = [pose]
        self.mapper.reset()
        self._navigator = self._new_navigator()
        rate = self.config.mapping.rate_hz
        self._next_scan_s = 1.0 / rate if rate > 0 else math.inf

    def _new_navigator(self) -> Navigator:
        return Navigator(self.config.navigation, self.config.base, self.map_grid, self.mapper)

    def start_cells(self, near: tuple[float, float] | None = None, within_m: float = math.inf) -> np.ndarray:
        """Flat indexes of the navigable cells with room for the planner's safety padding, in the
        largest such region; with ``near``, only those a navigable path of at most ``within_m`` joins to
        that point (a fleet starting in one region, not behind a wall)."""
        gt, nav = self.ground_truth, self.config.navigation
        roomy = gt.navigable & (
            gt.clearance_m >= self.config.base.radius_m + nav.lethal_padding_m + gt.grid.resolution_m
        )
        labels, count = components(roomy)
        if count == 0:
            raise ValueError(f"scene {self.scene.name!r} has no navigable cell for the base")
        largest = 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
        region = labels == largest
        if near is not None:
            source = np.zeros_like(region)
            source[gt.grid.to_cell(*near)] = True
            region &= gt.distance_field(source) <= within_m
            if not region.any():
                raise ValueError(
                    f"no cell with room for the base lies within {within_m} m of path from "
                    f"({near[0]:.2f}, {near[1]:.2f}) in scene {self.scene.name!r}"
                )
        return np.flatnonzero(region)

    def random_pose(self, cells: np.ndarray | None = None) -> Pose2D:
        """A pose on one of ``cells`` (default: :meth:`start_cells`), facing a random way: the next draw
        of this robot's start stream. Repeated draws pass the cells once computed."""
        cells = self.start_cells() if cells is None else cells
        cell = int(cells[self._start_rng.integers(cells.size)])
        iy, ix = divmod(cell, self.ground_truth.grid.cols)
        x, y = self.ground_truth.grid.cell_center(iy, ix)
        return (x, y, float(self._start_rng.uniform(-math.pi, math.pi)))

    @property
    def time_s(self) -> float:
        return self._time_s

    def base_pose(self) -> Pose2D:
        return self._pose

    @property
    def path_length_m(self) -> float:
        """Distance the base has driven since reset (executed motion, not plans)."""
        return self._path_length_m

    @property
    def trajectory(self) -> list[Pose2D]:
        """Base poses at reset and after every step."""
        return list(self._trajectory)

    # -- time ----------------------------------------------------------------------------------

    def step(self, dt_s: float) -> None:
        """Advance sim time by ``dt_s``: move the base under the running action, scan at the map rate."""
        dt, n = substeps(dt_s, self.config.base.control_period_s)
        for _ in range(n):
            self.substep(dt / n)
        self.end_step()

    def end_step(self) -> None:
        """Close a step: its last pose joins the trajectory."""
        self._trajectory.append(self._pose)

    def substep(self, dt: float) -> None:
        """One sub-step of :meth:`step` (a fleet interleaves its robots' sub-steps on one clock)."""
        v, w = self._navigator.command(self._pose, self._time_s, dt)
        x, y, yaw = self._pose
        if abs(w) < 1e-9:
            nx, ny = x + v * math.cos(yaw) * dt, y + v * math.sin(yaw) * dt
        else:
            nx = x + v / w * (math.sin(yaw + w * dt) - math.sin(yaw))
            ny = y - v / w * (math.cos(yaw + w * dt) - math.cos(yaw))
        bumped_at, lasting = None, True
        if v != 0.0 and self.ground_truth.collides(nx, ny):
            bumped_at = self.ground_truth.contact_point(nx, ny)
            nx, ny = self._slide((x, y), (nx, ny), bumped_at)
        robot_at = self.neighbours.contact_point(nx, ny) if v != 0.0 and self.neighbours is not None else None
        if robot_at is not None:  # another robot moves on: a bump, but not one for the bump layer
            nx, ny = self._slide((x, y), (nx, ny), robot_at)
            if bumped_at is None:
                bumped_at, lasting = robot_at, False
        moved = math.hypot(nx - x, ny - y)
        self._pose = (nx, ny, wrap_angle(yaw + w * dt))
        self._path_length_m += moved
        self._time_s += dt
        self._navigator.on_motion(moved, bumped_at, self._time_s, self._pose, lasting=lasting)
        while self._time_s >= self._next_scan_s - 1e-9:
            self.update_map()
            self._next_scan_s += 1.0 / self.config.mapping.rate_hz

    def _slide(
        self, start: tuple[float, float], end: tuple[float, float], contact: tuple[float, float]
    ) -> tuple[float, float]:
        """Where a blocked move ends: slid along the obstacle if that is free, else where it started."""
        sx, sy = slide_along(start, end, contact)
        free = (
            math.hypot(sx - start[0], sy - start[1]) > 1e-6
            and not self.ground_truth.collides(sx, sy)
            and (self.neighbours is None or self.neighbours.contact_point(sx, sy) is None)
        )
        return (sx, sy) if free else start

    def change_scene(self, scene: Scene) -> None:
        """Swap in the same home with objects moved, removed or added (:mod:`.home_changes`).

        Ray caster, camera renderer, lidar and ground truth are rebuilt from ``scene``; pose, time, the
        running action and the robot's own map stay, so the robot finds out by looking. Raises
        ValueError, changing nothing, if rooms or walls differ or an object would stand on the robot.
        The robots of a fleet share their world: it changes through
        :meth:`SimFleet.change_scene <sage.services.sim.fleet.SimFleet.change_scene>`.
        """
        if self.neighbours is not None:
            raise ValueError("this robot shares its world with a fleet: change it with SimFleet.change_scene")
        self.world = self.world.changed(scene, self.config, [self._pose[:2]])

    # -- sensors -------------------------------------------------------------------------------

    def camera_pose(self, base_pose: Pose2D | None = None) -> np.ndarray:
        """``T_map_cam`` of the camera on the base (at ``base_pose`` or where the base is)."""
        return camera_pose(self._pose if base_pose is None else base_pose, self.config.camera)

    @property
    def K(self) -> np.ndarray:
        return self.renderer.K.copy()

    def render_rgbd(self, base_pose: Pose2D | None = None) -> RGBDObservation:
        """Render the camera's view now, from the base or from ``base_pose`` (views along a path that
        the base does not drive, as the perception calibration takes them).

        ``room_type`` is the room type the view mostly shows (its surface points' rooms), not the
        room the camera stands in: a scorer looking from a hallway into a bedroom sees a bedroom.
        """
        T = self.camera_pose(base_pose)
        images = self._render(T, self._depth_rng)
        ids = images.instance_ids.ravel()
        counts = np.bincount(ids[ids > 0])  # most pixels are walls and floor: counting them costs 4x
        pixels = {int(i): int(counts[i]) for i in np.flatnonzero(counts)}
        return RGBDObservation(
            rgb=images.rgb,
            depth=images.depth,
            instance_ids=images.instance_ids,
            K=self.renderer.K.copy(),
            T_map_cam=T,
            stamp_s=self._time_s,
            room_type=self.ground_truth.room_type_in_view(images.depth, self.renderer.K, T),
            categories={i: self.world.categories[i] for i in pixels},
            pixels=pixels,
        )

    def _render(self, T_map_cam: np.ndarray, noise: np.random.Generator | None = None) -> RenderedImages:
        images = self.renderer.render(T_map_cam, noise)
        return images if self.neighbours is None else self.neighbours.overlay(images, T_map_cam)

    def update_map(self) -> None:
        """One lidar scan into the log-odds mapper, at the (optionally noisy) pose the robot believes."""
        ranges = self.lidar.scan(self._pose, self._lidar_rng)
        if self.neighbours is not None:
            ranges = self.neighbours.scan(self._pose, self.lidar.angles, ranges)
        mapping = self.config.mapping
        x, y, yaw = self._pose
        if mapping.pose_noise_std_m > 0.0 or mapping.pose_noise_std_rad > 0.0:
            # numpy's normal() with a zero scale returns the mean, so both draws are always taken
            dx, dy, dyaw = self._pose_rng.normal(
                0.0, (mapping.pose_noise_std_m, mapping.pose_noise_std_m, mapping.pose_noise_std_rad)
            )
            x, y, yaw = x + float(dx), y + float(dy), yaw + float(dyaw)
        self.mapper.integrate(ranges, self.lidar.angles, (x, y, yaw), self.config.lidar.max_range_m)

    def occupancy(self) -> OccupancyGridData:
        return OccupancyGridData(
            grid=self.mapper.occupancy().copy(),
            resolution_m=self.map_grid.resolution_m,
            origin_xy=self.map_grid.origin_xy,
            stamp_s=self._time_s,
        )

    # -- navigation ----------------------------------------------------------------------------

    def goto(self, x: float, y: float, yaw: float | None = None, timeout_s: float | None = None) -> int:
        """navigate_to_pose: start driving to ``(x, y)`` (then turn to ``yaw`` if given); an action id.

        Malformed arguments raise ValueError; a goal that cannot be reached gives an action that
        ends ``failed`` with a reason (see :class:`~sage.services.sim.navigation.ActionStatus`).
        """
        gx, gy = _number("x", x), _number("y", y)
        gyaw = None if yaw is None else wrap_angle(_number("yaw", yaw))
        timeout = _timeout(timeout_s, self.config.navigation.default_goto_timeout_s)
        action = self._navigator.goto((gx, gy), gyaw, timeout, self._time_s, self._pose)
        log.debug(
            "goto %d to (%.2f, %.2f) yaw %s: %s", action, gx, gy, gyaw, self.action_status(action).state
        )
        return action

    def spin(self, angle_rad: float, timeout_s: float | None = None) -> int:
        """Turn in place by ``angle_rad`` (counter-clockwise positive, at most 4 pi either way)."""
        angle = _number("angle_rad", angle_rad)
        if abs(angle) > MAX_SPIN_RAD:
            raise ValueError(f"angle_rad must lie within +-{MAX_SPIN_RAD:.4f}, got {angle}")
        timeout = _timeout(timeout_s, self.config.navigation.default_spin_timeout_s)
        return self._navigator.spin(angle, timeout, self._time_s)

    def cancel(self, action_id: int) -> ActionStatus:
        """Cancel an action (no effect once it has ended); its status."""
        return self._navigator.cancel(int(action_id), self._time_s)

    def action_status(self, action_id: int) -> ActionStatus:
        return self._navigator.status(int(action_id))

    @property
    def active_action(self) -> int | None:
        return self._navigator.active

    # -- ground truth --------------------------------------------------------------------------

    def geodesic_distance(self, from_xy: tuple[float, float], to_cells_mask: np.ndarray) -> float:
        """Shortest navigable path (m) on the ground-truth grid from a point to the masked cells."""
        return self.ground_truth.geodesic_distance(from_xy, to_cells_mask)

    def visible_pixels(self, instance_ids: Iterable[int], base_pose: Pose2D | None = None) -> dict[int, int]:
        """Pixels each instance covers in the camera image from ``base_pose`` (default: now)."""
        images = self._render(self.camera_pose(base_pose))
        return visible_pixels(instance_ids, images.instance_ids)

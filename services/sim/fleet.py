"""Several robots in one simulated home: one world, N bases, one sim clock (issue 22).

:class:`SimFleet` builds the :class:`~sage.services.sim.world.SimWorld` once (scene, ray caster,
camera, lidar, ground truth) and one :class:`~sage.services.sim.core.SimCore` per robot in it. Each
robot keeps its own pose, navigator, log-odds SLAM map, random streams, path length and trajectory.
Robot ``i`` draws its streams from the seed ``(seed, i)`` and robot 0 from ``seed`` itself, so robot 0
starts where ``SimCore(scene, config, seed)`` starts and a fleet of one *is* that SimCore, bit for bit.
:meth:`SimFleet.step` advances every robot in lock-step sub-steps of the base's control period, robot
after robot within a sub-step, on one clock. Seeded start poses lie at least
``fleet.start_separation_m`` apart (and, with ``fleet.start_within_m``, near the first robot's);
``fleet.start_poses`` gives any robot's pose instead.

Each robot meets the others as obstacles (:class:`OtherBases`): a disc of the base's radius, standing
``fleet.body_height_m`` high.

* **Motion**: a sub-step that would bring two discs closer than two radii is refused like a bump (the
  base slides along the other one if it can). The navigator hears the contact and replans, but does
  not mark it in its bump layer: the other robot moves on, and the lidar map shows it while it stays.
* **Lidar**: the other discs are in every scan (ray/circle intersection, the nearer of it and the
  scene's range), so each SLAM map shows them where they stand and its log-odds clear them once they
  have left. Their returns carry no range noise.
* **Camera**: they are upright cylinders overlaid on the depth image (the nearer surface wins) with
  instance id 0 and ``fleet.body_color_rgb`` shaded as the scene is, so the memory and the detectors
  see a robot-shaped obstacle, not a hole and not an object. Their depth carries no depth noise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from sage.common.geometry.camera import backproject
from sage.common.scene import MeshData, Scene
from sage.services.sim.config import MAX_FLEET_ROBOTS, FleetConfig, SimConfig
from sage.services.sim.core import Pose2D, SimCore, substeps
from sage.services.sim.render import AMBIENT, DIFFUSE, RenderedImages
from sage.services.sim.world import SimWorld

MAX_START_DRAWS = 500
"""Seeded start poses a robot draws at most to find one clear of the others'."""


def circle_entry(
    origin_xy: tuple[float, float], dirs_xy: np.ndarray, centre_xy: np.ndarray, radius: float
) -> np.ndarray:
    """Ray parameters ``t >= 0`` at which rays ``origin + t * dir`` (dirs N x 2, any length) enter a
    disc; inf where a ray misses it or starts inside it."""
    qx, qy = origin_xy[0] - centre_xy[0], origin_xy[1] - centre_xy[1]
    dx, dy = dirs_xy[:, 0], dirs_xy[:, 1]
    a = dx * dx + dy * dy
    b = qx * dx + qy * dy
    c = qx * qx + qy * qy - radius * radius
    disc = b * b - a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (-b - np.sqrt(disc)) / a
    return np.where((disc >= 0.0) & (a > 0.0) & (t >= 0.0) & (c > 0.0), t, np.inf)


class OtherBases:
    """The robots of a fleet other than robot ``index``, as that robot's obstacles (the core's
    :class:`~sage.services.sim.world.Neighbours`)."""

    def __init__(self, fleet: SimFleet, index: int) -> None:
        self._fleet = fleet
        self._index = index
        cfg = fleet.config
        self._radius = cfg.base.radius_m
        self._height = fleet.fleet_config.body_height_m
        self._color = np.asarray(fleet.fleet_config.body_color_rgb, dtype=np.float32) * np.float32(255.0)
        self._in_scan_plane = cfg.lidar.mount_height_m <= self._height
        self._max_range_m = cfg.lidar.max_range_m
        self._max_depth_m = cfg.camera.max_depth_m
        camera, K = cfg.camera, fleet.world.renderer.K
        # pixel centres' rays in the camera frame at z = 1: x per column, y per row
        w, h = camera.width_px, camera.height_px
        self._cols = backproject(np.arange(w), np.zeros(w), np.ones(w), K)[:, 0]
        self._rows = backproject(np.zeros(h), np.arange(h), np.ones(h), K)[:, 1]

    def centres(self) -> np.ndarray:
        """The other bases' centres now (K x 2)."""
        robots = list(self._fleet.robots.values())
        return np.array(
            [r.base_pose()[:2] for i, r in enumerate(robots) if i != self._index], dtype=np.float64
        ).reshape(-1, 2)

    def contact_point(self, x: float, y: float) -> tuple[float, float] | None:
        """Where a base at ``(x, y)`` touches the nearest other base it would overlap (None: none)."""
        centres = self.centres()
        offsets = np.array([x, y]) - centres
        distances = np.hypot(offsets[:, 0], offsets[:, 1])
        if distances.size == 0 or distances.min() >= 2.0 * self._radius:
            return None
        k = int(np.argmin(distances))
        centre, distance = centres[k], max(float(distances[k]), 1e-9)
        touch = centre + offsets[k] * (self._radius / distance)
        return float(touch[0]), float(touch[1])

    def scan(self, pose: Pose2D, angles: np.ndarray, ranges: np.ndarray) -> np.ndarray:
        """The scan with the other discs in it, where the scan plane crosses them and within range."""
        if not self._in_scan_plane:
            return ranges
        heading = angles + pose[2]
        dirs = np.stack([np.cos(heading), np.sin(heading)], axis=1)
        out = ranges.copy()
        for centre in self.centres():
            t = circle_entry((pose[0], pose[1]), dirs, centre, self._radius)
            out = np.minimum(out, np.where(t <= self._max_range_m, t, np.inf).astype(out.dtype))
        return out

    def overlay(self, images: RenderedImages, T_map_cam: np.ndarray) -> RenderedImages:
        """The images with each other base drawn in as an upright cylinder where it is the nearer surface.

        The simulator's camera is level (:func:`~sage.services.sim.render.camera_pose`): a pixel ray's
        horizontal part depends on its column alone and its vertical part on its row alone, so the
        cylinder's side is met per column, and only the columns that meet it get a per-pixel test.
        """
        R, origin = T_map_cam[:3, :3], T_map_cam[:3, 3]
        if abs(R[0, 1]) > 1e-6 or abs(R[1, 1]) > 1e-6 or abs(R[2, 0]) > 1e-6 or abs(R[2, 2]) > 1e-6:
            raise ValueError("other robots are drawn for a level camera only (camera_pose)")
        dirs_xy = self._cols[:, None] * R[:2, 0] + R[:2, 2]  # W x 2, camera z = 1: t is depth
        dirs_z = (self._rows * R[2, 1]).astype(np.float32)  # H
        near = np.full(images.depth.shape, np.inf, dtype=np.float32)  # image-sized work in float32
        cos = np.zeros(images.depth.shape, dtype=np.float32)
        for centre in self.centres():
            t_col = circle_entry((float(origin[0]), float(origin[1])), dirs_xy, centre, self._radius)
            meets = np.flatnonzero(t_col <= self._max_depth_m)
            if meets.size == 0:  # out of view or of range
                continue
            cols = slice(int(meets[0]), int(meets[-1]) + 1)  # a disc spans one run of columns
            t, c = self._cylinder(origin, dirs_xy[cols], dirs_z, centre, t_col[cols])
            region, shade = near[:, cols], cos[:, cols]
            closer = t < region
            region[closer] = t[closer]
            shade[closer] = c[closer]
        drawn = (near <= self._max_depth_m) & ((images.depth <= 0.0) | (near < images.depth))
        if not drawn.any():
            return images
        rgb, depth, ids = images.rgb.copy(), images.depth.copy(), images.instance_ids.copy()
        rgb[drawn] = ((AMBIENT + DIFFUSE * cos[drawn])[:, None] * self._color).astype(np.uint8)
        depth[drawn] = near[drawn]
        ids[drawn] = 0
        return RenderedImages(rgb=rgb, depth=depth, instance_ids=ids)

    def _cylinder(
        self,
        origin: np.ndarray,
        dirs_xy: np.ndarray,
        dirs_z: np.ndarray,
        centre: np.ndarray,
        t_col: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each pixel's depth to one cylinder (H x columns, inf: it misses) and its shading cosine
        |n . v|, from ``t_col``, the depth at which each column's rays meet its side."""
        norm = np.sqrt((dirs_xy * dirs_xy).sum(axis=1)[None, :] + (dirs_z * dirs_z)[:, None]).astype(
            np.float32
        )
        hit = np.where(np.isfinite(t_col), t_col, 0.0)[:, None] * dirs_xy + origin[:2] - centre
        facing = np.abs((hit * dirs_xy).sum(axis=1)) / self._radius  # |n . d| of the side, per column
        t32 = t_col.astype(np.float32)
        z = np.float32(origin[2]) + t32[None, :] * dirs_z[:, None]
        side = np.where((z >= 0.0) & (z <= self._height), t32[None, :], np.float32(np.inf))
        cos = facing.astype(np.float32)[None, :] / norm
        if origin[2] > self._height:  # the top disc shows from above
            with np.errstate(divide="ignore"):
                t_row = np.where(dirs_z < 0.0, (self._height - origin[2]) / dirs_z, np.inf)
            top_x = origin[0] - centre[0] + np.where(np.isfinite(t_row), t_row, 0.0)[:, None] * dirs_xy[:, 0]
            top_y = origin[1] - centre[1] + np.where(np.isfinite(t_row), t_row, 0.0)[:, None] * dirs_xy[:, 1]
            top = np.where(np.hypot(top_x, top_y) <= self._radius, t_row[:, None], np.inf)
            cos = np.where(top < side, np.abs(dirs_z)[:, None] / norm, cos)
            side = np.minimum(side, top)
        return side, cos


class SimFleet:
    """Robots ``robot_ids`` in one home on one clock, deterministic for a scene, configs and a seed."""

    def __init__(
        self,
        scene: Scene,
        config: SimConfig,
        seed: int,
        robot_ids: Sequence[str] = ("robot0",),
        fleet: FleetConfig | None = None,
        meshes: Mapping[str, MeshData] | None = None,
    ) -> None:
        self.config = config
        self.fleet_config = fleet if fleet is not None else FleetConfig()
        ids = list(robot_ids)
        self._check(ids)
        self.world = SimWorld.build(scene, config, meshes)
        self.robots: dict[str, SimCore] = {
            robot: SimCore(scene, config, seed, meshes, world=self.world, robot_index=i)
            for i, robot in enumerate(ids)
        }
        if len(ids) > 1:
            for i, core in enumerate(self.robots.values()):
                core.neighbours = OtherBases(self, i)
        self.reset()

    def _check(self, ids: list[str]) -> None:
        fleet, diameter = self.fleet_config, 2.0 * self.config.base.radius_m
        if not 1 <= len(ids) <= MAX_FLEET_ROBOTS or len(set(ids)) != len(ids):
            raise ValueError(f"a fleet has 1 to {MAX_FLEET_ROBOTS} distinct robot ids, got {ids}")
        unknown = sorted(set(fleet.start_poses) - set(ids))
        if unknown:
            raise ValueError(f"fleet.start_poses names {', '.join(unknown)}, not a robot of {ids}")
        if len(ids) > 1 and self.config.start_pose is not None:
            raise ValueError("sim.start_pose places one robot; give a fleet's poses in fleet.start_poses")
        if len(ids) > 1 and fleet.start_separation_m <= diameter:
            raise ValueError(
                f"fleet.start_separation_m is {fleet.start_separation_m} m, but two bases need more than "
                f"their diameter ({diameter:.2f} m) between their centres"
            )

    @property
    def time_s(self) -> float:
        return next(iter(self.robots.values())).time_s

    def reset(self) -> None:
        """Start every robot over: given start poses first, then seeded ones clear of those placed."""
        given = dict(self.fleet_config.start_poses)
        first = next(iter(self.robots))
        if len(self.robots) == 1 and first not in given and self.config.start_pose is not None:
            given[first] = self.config.start_pose
        poses: dict[str, Pose2D] = {}
        for robot, pose in given.items():
            poses[robot] = self.robots[robot].checked_pose(pose)
            self._check_apart(robot, poses, 2.0 * self.config.base.radius_m)
        for robot, core in self.robots.items():
            if robot not in poses:
                poses[robot] = self._seeded_pose(robot, core, poses)
        for robot, core in self.robots.items():
            core.place(poses[robot])
        for core in self.robots.values():
            core.update_map()

    def _check_apart(self, robot: str, poses: dict[str, Pose2D], least_m: float) -> None:
        x, y, _ = poses[robot]
        for other, (ox, oy, _) in poses.items():
            if other != robot and math.hypot(x - ox, y - oy) <= least_m:
                raise ValueError(
                    f"the start poses of {other} and {robot} are {math.hypot(x - ox, y - oy):.2f} m apart; "
                    f"two bases need more than {least_m:.2f} m"
                )

    def _seeded_pose(self, robot: str, core: SimCore, placed: dict[str, Pose2D]) -> Pose2D:
        separation, within = self.fleet_config.start_separation_m, self.fleet_config.start_within_m
        first = next(iter(self.robots))
        if within is None or robot == first:
            cells = core.start_cells()
        else:
            cells = core.start_cells(placed[first][:2], within)
        for _ in range(MAX_START_DRAWS):
            x, y, yaw = core.random_pose(cells)
            if all(math.hypot(x - ox, y - oy) >= separation for ox, oy, _ in placed.values()):
                return (x, y, yaw)
        raise ValueError(
            f"no seeded start pose for {robot} lies {separation} m from the other robots' after "
            f"{MAX_START_DRAWS} draws; lower fleet.start_separation_m or give fleet.start_poses"
        )

    def step(self, dt_s: float) -> None:
        """Advance the one clock by ``dt_s``: every robot's sub-steps in lock-step (:meth:`SimCore.step`)."""
        dt, n = substeps(dt_s, self.config.base.control_period_s)
        cores = list(self.robots.values())
        for _ in range(n):
            for core in cores:
                core.substep(dt / n)
        for core in cores:
            core.end_step()

    def change_scene(self, scene: Scene) -> None:
        """Swap in the same home with objects changed for every robot at once (:meth:`SimCore.change_scene`)."""
        world = self.world.changed(scene, self.config, [c.base_pose()[:2] for c in self.robots.values()])
        self.world = world
        for core in self.robots.values():
            core.world = world

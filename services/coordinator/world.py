"""The coordinator's world model: every map and node set, updated from plain inputs, no behaviour.

:class:`SearchWorld` turns the inputs (SLAM grid, base pose, similarity, detections, memory nodes,
liveness) into the products the behavior tree decides on, in the order of the thesis pipeline (Figure 1):

1. exploration map: cast the newly recorded poses (section 3.2);
2. relevance maps: fixed-rate updates from the current pose (section 3.5);
3. frontiers: algorithm 1 on the inflated exploration map, recomputed where it or the SLAM grid changed;
4. frontier scores: algorithms 2 and 3 on the value map (updated per similarity sample, algorithm 4);
5. relevance filtering of frontier, memory and detection nodes;
6. exploration-memory weighting (eqs. 26 to 32) into one ranked candidate list; detection nodes are
   fused (eqs. 33 to 38) as they arrive.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

import numpy as np

from sage.common.geometry.grid import GridGeometry

from .approach import Pose2D, approach_pose
from .config import CoordinatorConfig
from .detections import DetectionTrack, DetectionTracker
from .exploration_map import ExplorationMap, explored_values, inflated_values
from .frontiers import FrontierTracker
from .fusion import (
    NodeCosts,
    aggregated_cost,
    cost_weight,
    exploration_scores,
    memory_scores,
    memory_support,
    node_distance,
    noisy_or,
    proximity_weight,
    source_weights,
)
from .geodesic import PathDistance
from .grid import Box, mask_box, pad_box, segment_clear, union_boxes, validate_occupancy
from .nodes import SearchNode, believed_scores, positions_xy
from .observations import DetectionObservation
from .obstacles import ObstacleField
from .relevance import RelevanceMap
from .value_map import ValueMap
from .visibility import SharedVisibility

log = logging.getLogger(__name__)

SOURCES = ("scorer", "detector", "memory")
"""Services whose liveness the coordinator follows (DESIGN.md rule 7)."""

_FRONTIER_WINDOW_PAD_CELLS = 2


class SearchWorld:
    """Maps, node sets and their fusion for one robot; reset per task except the SLAM grid and liveness."""

    def __init__(self, config: CoordinatorConfig) -> None:
        self.config = config
        self.geometry: GridGeometry | None = None
        self.occupancy: np.ndarray | None = None
        horizon = max(config.costmap.inflation_radius_m, config.clearance_m) + 0.1
        self.obstacles = ObstacleField(horizon)
        self.exploration = ExplorationMap(config.exploration_map, config.camera.hfov_deg)
        self.value_map = ValueMap(config.value_map, config.camera.hfov_deg)
        self.relevance = {
            "exploration": RelevanceMap("exploration", config.relevance.exploration),
            "memory": RelevanceMap("memory", config.relevance.memory),
            "detection": RelevanceMap("detection", config.relevance.detection),
        }
        self.frontier_tracker = FrontierTracker(config.frontiers)
        self.detections = DetectionTracker(config.detection)
        self.alive = dict.fromkeys(SOURCES, True)
        self.pose: tuple[float, float, float] | None = None
        self.memory_nodes: list[SearchNode] = []
        self.blacklist: list[tuple[float, float]] = []
        self.claimed_xy = np.zeros((0, 2))
        """Places other robots of the fleet have claimed (own map frame), set by the core every tick."""
        self.held_by_fleet = 0
        """Frontier and memory nodes the last scoring left out because another robot claimed them."""
        self.frontier_nodes: list[SearchNode] = []
        self.memory_view: list[SearchNode] = []
        self.candidates: list[SearchNode] = []
        self.detection_nodes: list[SearchNode] = []
        self._suppressed_tracks: set[int] = set()
        self._visibility: SharedVisibility | None = None
        self._frontier_dirty: Box | None = None
        self._occupancy_version = 0
        self._path_distance = PathDistance()
        self._frontier_costs = NodeCosts()

    # ----------------------------------------------------------------------------------------- inputs

    def reset_task(self, n_channels: int) -> None:
        """Clear everything that belongs to one task; the SLAM grid, pose and liveness stay."""
        self.exploration.reset()
        self.value_map.reset(n_channels)
        for rmap in self.relevance.values():
            rmap.reset()
        self.frontier_tracker.reset()
        self.detections.reset()
        self.memory_nodes = []
        self.blacklist = []
        self.claimed_xy = np.zeros((0, 2))
        self.frontier_nodes, self.memory_view, self.candidates, self.detection_nodes = [], [], [], []
        self._suppressed_tracks = set()
        if self.pose is not None:
            self.exploration.record_pose(*self.pose)

    def set_occupancy(self, grid: np.ndarray, resolution_m: float, origin_xy: Sequence[float]) -> None:
        """A new SLAM grid; the maps follow its geometry and frontiers are redone where it changed."""
        validate_occupancy(grid)
        if len(origin_xy) != 2:
            raise ValueError(f"origin_xy must be (x, y), got {origin_xy!r}")
        geometry = GridGeometry(
            grid.shape[0], grid.shape[1], float(resolution_m), float(origin_xy[0]), float(origin_xy[1])
        )
        occupancy = np.array(grid, dtype=np.int8, copy=True)
        changed_obstacles = self.obstacles.update(occupancy, geometry)
        if geometry != self.geometry or self.occupancy is None:
            self.frontier_tracker.set_geometry(geometry)
            changed: Box | None = (0, geometry.rows - 1, 0, geometry.cols - 1)
        else:
            moved_cells = mask_box(self.occupancy != occupancy)
            if moved_cells is None:  # the same grid again: keep the array, so casts made on it are reused
                occupancy = self.occupancy
            changed = union_boxes(moved_cells, changed_obstacles)
        self._frontier_dirty = union_boxes(self._frontier_dirty, changed)
        if changed is not None:
            self._frontier_costs.clear()
        self.exploration.set_geometry(geometry)
        self.value_map.set_geometry(geometry)
        for rmap in self.relevance.values():
            rmap.set_geometry(geometry)
        self.geometry = geometry
        self.occupancy = occupancy
        self._occupancy_version += 1

    def set_pose(self, x_m: float, y_m: float, yaw_rad: float, record: bool = True) -> None:
        """The latest base pose; ``record`` adds it to the task's poses for the exploration map."""
        self.pose = (float(x_m), float(y_m), float(yaw_rad))
        if record:
            self.exploration.record_pose(*self.pose)

    def add_similarity(
        self, values: np.ndarray, x_m: float, y_m: float, yaw_rad: float, observing: bool
    ) -> bool:
        """Algorithm 4 for one similarity sample; False when there is no SLAM grid to project onto yet."""
        if self.occupancy is None or self.geometry is None:
            return False
        self.value_map.update(self.occupancy, self.visibility(), values, x_m, y_m, yaw_rad, observing)
        return True

    def add_detections(
        self, observations: Sequence[DetectionObservation], stamp_s: float, soft_threshold: float
    ) -> None:
        """One detector frame: associate to tracks and fuse on arrival (eqs. 33 to 38)."""
        self.detections.update(observations, stamp_s, self.fuse_detections, soft_threshold)

    def set_memory_nodes(self, nodes: list[SearchNode]) -> None:
        """The memory's latest answer for the task's prompt (replaces the previous one)."""
        self.memory_nodes = nodes

    # ----------------------------------------------------------------------------------------- fusion

    def fuse_detections(self, xy: np.ndarray, s_det: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Eqs. 33 to 38 for N detections: (s_map, s_mem, s_fused); dropped terms are reported, not used."""
        fusion = self.config.fusion
        s_map = np.clip(self.value_map.mean_value(xy, fusion.r_value_m, channel=0), 0.0, 1.0)
        mem_xy = positions_xy(self.memory_nodes)
        mem_scores = believed_scores(self.memory_nodes)
        s_mem = memory_support(xy, mem_xy, mem_scores, fusion.sigma_mem_m, fusion.memory_cutoff_sigmas)
        weights = source_weights(fusion, self.alive)
        s_fused = noisy_or(np.stack([s_det, s_map, s_mem], axis=1), weights)
        return s_map, s_mem, s_fused

    # ----------------------------------------------------------------------------------------- per tick

    def update(self, now_s: float) -> None:
        """Run the per-tick pipeline (module docstring, steps 1 to 6)."""
        if self.occupancy is None or self.geometry is None or self.pose is None:
            return
        self.exploration.cast_pending(self.occupancy, self.visibility())
        self._update_relevance(now_s)
        dirty = union_boxes(self.exploration.take_changed(), self._frontier_dirty)
        self._frontier_dirty = None
        if dirty is not None:
            self.refresh_frontiers(dirty)
        self.score_nodes(now_s)

    def _update_relevance(self, now_s: float) -> None:
        assert self.occupancy is not None and self.geometry is not None and self.pose is not None
        steps = {name: rmap.due_steps(now_s) for name, rmap in self.relevance.items()}
        if not any(steps.values()):
            return
        configs = [rmap.config for rmap in self.relevance.values()]
        max_range = max(c.max_range_m for c in configs)
        hfov = math.radians(max(c.sector_fov_deg for c in configs))
        x, y, yaw = self.pose
        visible = self.visibility().cast(self.occupancy, self.geometry, x, y, yaw, hfov, max_range)
        for name, rmap in self.relevance.items():
            rmap.update(visible, steps[name])

    def refresh_frontiers(self, dirty: Box) -> None:
        """Algorithm 1: recompute frontier cells where the inflated map may have changed, then cluster.

        A cell's frontier status depends on its 4-neighbours, so the box is grown by one cell, and the
        inflated map is built one cell further still. Only the clusters that touch the box are labelled again.
        """
        assert self.occupancy is not None and self.geometry is not None
        assert self.obstacles.distance_m is not None and self.exploration.seen is not None
        out = pad_box(dirty, 1, self.geometry)
        r0, r1, c0, c1 = pad_box(out, 1, self.geometry)
        window = np.s_[r0 : r1 + 1, c0 : c1 + 1]
        explored = explored_values(self.occupancy[window], self.exploration.seen[window])
        inflated = inflated_values(explored, self.obstacles.distance_m[window], self.config.clearance_m)
        self.frontier_tracker.refresh(inflated, r0, c0, out)
        self.frontier_tracker.cluster(self.geometry)

    def score_nodes(self, now_s: float) -> None:
        """Steps 4 to 6 of the pipeline: frontier and memory nodes scored, filtered and ranked into the
        candidates (algorithms 2 and 3, eqs. 26 to 32), and relevance filtering of the detection tracks."""
        assert self.occupancy is not None and self.geometry is not None and self.pose is not None
        f_xy, f_score = self._score_frontiers()
        m_xy = self._observe_memory_nodes()
        self.held_by_fleet = 0
        candidates = self._weigh_frontiers(f_xy, f_score) + self._weigh_memory(m_xy)
        candidates.sort(key=lambda n: -n.score)
        self.candidates = candidates
        self._filter_detections(now_s)

    def _score_frontiers(self) -> tuple[np.ndarray, np.ndarray]:
        """Algorithms 2 and 3: each frontier's value-map score (max-pooled) and whether it was observed."""
        frontiers = self.frontier_tracker.frontiers
        f_xy = np.array([(f.x_m, f.y_m) for f in frontiers]).reshape(-1, 2)
        cfg = self.config.frontiers
        pool = self.value_map.max_score if cfg.value_pooling == "max" else self.value_map.median_score
        f_score, f_observed = pool(f_xy, cfg.value_query_radius_m)
        self.frontier_nodes = [
            SearchNode(f.frontier_id, (f.x_m, f.y_m, 0.0), float(s), "frontier", bool(o))
            for f, s, o in zip(frontiers, f_score, f_observed, strict=True)
        ]
        return f_xy, f_score

    def _observe_memory_nodes(self) -> np.ndarray:
        """The memory's nodes with their observed flag (seen in the value map's confidence); their xy."""
        m_xy = positions_xy(self.memory_nodes)
        _, m_observed = self.value_map.max_score(m_xy, self.config.frontiers.value_query_radius_m)
        self.memory_view = [
            SearchNode(n.node_id, n.position, n.score, "memory", bool(o), confidence=n.confidence)
            for n, o in zip(self.memory_nodes, m_observed, strict=True)
        ]
        return m_xy

    def _weigh_frontiers(self, f_xy: np.ndarray, f_score: np.ndarray) -> list[SearchNode]:
        """Relevance filtering and blacklist, then eqs. 26 to 31: proximity and costmap weights, beta."""
        assert self.occupancy is not None and self.geometry is not None and self.pose is not None
        assert self.obstacles.distance_m is not None
        cfg = self.config
        robot_xy = np.array(self.pose[:2])
        keep_f = ~self.relevance["exploration"].suppressed(f_xy, f_score) & ~self._excluded(f_xy)
        kept_frontiers = [n for n, k in zip(self.frontier_nodes, keep_f, strict=True) if k]
        if cfg.frontiers.ranking != "sage":
            return [
                SearchNode(n.node_id, n.position, float(s), "frontier", n.observed)
                for n, s in zip(
                    kept_frontiers, self._rank_frontiers(f_xy[keep_f], f_score[keep_f]), strict=True
                )
            ]
        fx, fs = f_xy[keep_f], np.maximum(f_score[keep_f], cfg.frontiers.score_floor)
        w_prox = proximity_weight(node_distance(fx, robot_xy), cfg.fusion.alpha_prox, cfg.fusion.r_prox_m)
        geometry, occupancy, distance_m = self.geometry, self.occupancy, self.obstacles.distance_m
        c_hat = self._frontier_costs.costs(
            fx,
            lambda xy: aggregated_cost(
                xy,
                geometry,
                occupancy,
                distance_m,
                cfg.robot_radius_m,
                cfg.costmap,
                cfg.fusion.r_cost_m,
                cfg.fusion.sigma_cost_m,
            ),
        )
        w_cost = cost_weight(c_hat, cfg.fusion.lambda_cost, cfg.fusion.min_cost_weight)
        f_fused = exploration_scores(fs, cfg.fusion.beta, w_prox, w_cost)
        return [
            SearchNode(n.node_id, n.position, float(s), "frontier", n.observed)
            for n, s in zip(kept_frontiers, f_fused, strict=True)
        ]

    def _rank_frontiers(self, f_xy: np.ndarray, f_score: np.ndarray) -> np.ndarray:
        """The baselines' frontier scores, highest first: the pooled value alone (``value``, VLFM's
        ``_get_best_frontier``), or 1 / (1 + path length) from the robot (``nearest``; unreachable: 0)."""
        if self.config.frontiers.ranking == "value":
            return f_score
        assert self.occupancy is not None and self.geometry is not None and self.pose is not None
        assert self.obstacles.distance_m is not None
        cost = self._path_distance.costs(
            self.occupancy,
            self._occupancy_version,
            self.obstacles.distance_m,
            self.geometry,
            self.config.clearance_m,
            (self.pose[0], self.pose[1]),
            f_xy,
            self.config.behavior.exploration_approach_radius_m,
        )
        return np.where(np.isfinite(cost), 1.0 / (1.0 + cost), 0.0)

    def _weigh_memory(self, m_xy: np.ndarray) -> list[SearchNode]:
        """Relevance filtering and blacklist of memory nodes, then eq. 32 (1 - beta); none while it is gone."""
        if not (self.alive["memory"] and self.memory_view):
            return []
        m_scores = believed_scores(self.memory_view)
        keep_m = ~self.relevance["memory"].suppressed(m_xy, m_scores) & ~self._excluded(m_xy)
        m_fused = memory_scores(m_scores, self.config.fusion.beta)
        return [
            SearchNode(n.node_id, n.position, float(s), "memory", n.observed, confidence=n.confidence)
            for n, s, k in zip(self.memory_view, m_fused, keep_m, strict=True)
            if k
        ]

    def _filter_detections(self, now_s: float) -> None:
        """Relevance filtering of detection tracks (section 3.5) into the unsuppressed detection nodes.

        Only tracks seen within max_gap_s (the tracker's active ones) can become candidates, so only theirs
        is re-checked; the others keep their last verdict (it only matters for status and pictures).
        """
        recent = self.detections.retire(now_s)
        d_xy = np.array([t.xy for t in recent]).reshape(-1, 2)
        d_suppressed = self.relevance["detection"].suppressed(d_xy, np.array([t.s_det for t in recent]))
        for track, suppressed in zip(recent, d_suppressed, strict=True):
            if suppressed:
                self._suppressed_tracks.add(track.track_id)
            else:
                self._suppressed_tracks.discard(track.track_id)
        self.detection_nodes = [
            self.detections.node(t)
            for t in self.detections.tracks.values()
            if t.track_id not in self._suppressed_tracks
        ]

    # ----------------------------------------------------------------------------------------- queries

    def _excluded(self, xy: np.ndarray) -> np.ndarray:
        """Nodes near a blacklisted place or near another robot's live claim (docs/concepts.md)."""
        claimed = _near(xy, self.claimed_xy, self.config.fleet.claim_radius_m)
        self.held_by_fleet += int(claimed.sum())
        return (
            _near(xy, np.array(self.blacklist).reshape(-1, 2), self.config.behavior.blacklist_radius_m)
            | claimed
        )

    def add_to_blacklist(self, xy: tuple[float, float]) -> None:
        """Exclude nodes near this place from the candidates for the rest of the task."""
        self.blacklist.append((float(xy[0]), float(xy[1])))

    def detection_candidate(self, now_s: float, hard_threshold: float) -> DetectionTrack | None:
        """The best sustained, unsuppressed track that may be approached, if any."""
        best = None
        # only active tracks can be sustained; in id order, as all tracks were, so ties go the same way
        for track in sorted(self.detections.retire(now_s), key=lambda t: t.track_id):
            if track.track_id in self._suppressed_tracks or not self.detections.is_sustained(track, now_s):
                continue
            if not self.detections.may_attempt(track, hard_threshold):
                continue
            if best is None or track.s_fused > best.s_fused:
                best = track
        return best

    def unobserved_in_sight(self) -> list[SearchNode]:
        """Candidate nodes not yet observed, within the sight horizon and in line of sight of the robot."""
        if self.occupancy is None or self.geometry is None or self.pose is None:
            return []
        nodes = [n for n in self.candidates if not n.observed]
        if not nodes:
            return []
        xy = positions_xy(nodes)
        robot = np.array(self.pose[:2])
        near = node_distance(xy, robot) <= self.config.behavior.sight_horizon_m
        clear = segment_clear(
            self.occupancy,
            self.geometry,
            np.repeat(robot[None], len(nodes), axis=0),
            xy,
            self.config.behavior.approach_los_ignore_m,
        )
        return [n for n, ok in zip(nodes, near & clear, strict=True) if ok]

    def goal_for(self, node: SearchNode) -> Pose2D:
        """ApproachPoseAdjustor: a safe goal for a node, or the node itself when none is found."""
        assert self.pose is not None
        b = self.config.behavior
        robot_xy = (self.pose[0], self.pose[1])
        pose = None
        if self.occupancy is not None and self.geometry is not None and self.obstacles.distance_m is not None:
            if node.source == "frontier":
                pose = approach_pose(
                    self.occupancy,
                    self.geometry,
                    self.obstacles.distance_m,
                    node.xy,
                    robot_xy,
                    0.0,
                    b.exploration_approach_radius_m,
                    self.config.clearance_m,
                    "target",
                    False,
                    0.0,
                )
            else:
                pose = approach_pose(
                    self.occupancy,
                    self.geometry,
                    self.obstacles.distance_m,
                    node.xy,
                    robot_xy,
                    b.approach_min_distance_m,
                    b.approach_max_distance_m,
                    self.config.clearance_m,
                    "robot",
                    True,
                    b.approach_los_ignore_m,
                )
        if pose is None:
            log.info(
                "no approach pose found for %s node %d; using the node's position", node.source, node.node_id
            )
            yaw = math.atan2(node.xy[1] - robot_xy[1], node.xy[0] - robot_xy[0])
            pose = Pose2D(node.xy[0], node.xy[1], yaw)
        return pose

    def exploration_grid(self) -> np.ndarray | None:
        """The exploration map as an int8 grid, or None before the first SLAM grid."""
        return None if self.occupancy is None else self.exploration.grid(self.occupancy)

    def visibility(self) -> SharedVisibility:
        """The one visibility cast per pose shared by the value, exploration and relevance maps: the longest
        range and widest field of view of them all, each map taking its own part (built once per grid
        resolution, its tables are reused)."""
        assert self.geometry is not None
        if self._visibility is None or self._visibility.resolution_m != self.geometry.resolution_m:
            cfg = self.config
            relevance = (cfg.relevance.exploration, cfg.relevance.memory, cfg.relevance.detection)
            self._visibility = SharedVisibility(
                self.geometry.resolution_m,
                max(
                    cfg.value_map.max_range_m,
                    cfg.exploration_map.max_range_m,
                    *(r.max_range_m for r in relevance),
                ),
                math.radians(max(cfg.camera.hfov_deg, *(r.sector_fov_deg for r in relevance))),
            )
        return self._visibility


def _near(xy: np.ndarray, places: np.ndarray, radius_m: float) -> np.ndarray:
    """(N,) which of the points ``xy`` lie within ``radius_m`` of any of ``places`` (both (., 2))."""
    if places.shape[0] == 0 or xy.shape[0] == 0:
        return np.zeros(xy.shape[0], dtype=bool)
    d = np.hypot(xy[:, None, 0] - places[None, :, 0], xy[:, None, 1] - places[None, :, 1])
    return np.asarray((d <= radius_m).any(axis=1))

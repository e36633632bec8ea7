"""The world model's per-tick pipeline: candidates, relevance filtering with the 0.8 exemption, liveness."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.services.coordinator.config import CoordinatorConfig
from sage.services.coordinator.nodes import memory_node
from sage.services.coordinator.observations import DetectionObservation
from sage.services.coordinator.world import SearchWorld

RES = 0.05


def room_world(width_m: float = 12.0, height_m: float = 6.0) -> SearchWorld:
    grid = np.zeros((round(height_m / RES), round(width_m / RES)), dtype=np.int8)
    grid[:2, :] = grid[-2:, :] = grid[:, :2] = grid[:, -2:] = 100
    world = SearchWorld(CoordinatorConfig())
    world.set_occupancy(grid, RES, (0.0, 0.0))
    world.set_pose(1.0, 3.0, 0.0)
    world.reset_task(n_channels=1)
    return world


def run(world: SearchWorld, seconds: float, start_s: float = 0.0) -> float:
    t = start_s
    for _ in range(round(seconds * 10)):
        t = round(t + 0.1, 6)
        assert world.pose is not None
        world.add_similarity(np.array([0.4]), *world.pose, observing=False)
        world.update(t)
    return t


def test_candidates_are_weighted_frontiers_and_memory_nodes_ranked_by_score():
    world = room_world()
    world.set_memory_nodes([memory_node(5, (9.0, 3.0, 0.5), 0.9), memory_node(6, (1.5, 1.0, 0.4), 0.2)])
    run(world, 1.0)
    scores = [n.score for n in world.candidates]
    assert scores == sorted(scores, reverse=True)
    memory = {n.node_id: n for n in world.candidates if n.source == "memory"}
    assert memory[5].score == pytest.approx(0.4 * 0.9)  # eq. 32 with beta = 0.6
    frontiers = [n for n in world.candidates if n.source == "frontier"]
    assert frontiers, "the cone of the first view has frontiers along its edges"
    for node in frontiers:
        raw = next(f for f in world.frontier_nodes if f.node_id == node.node_id)
        # eq. 31: at most s * beta * max(w_prox) * max(w_cost) = s * 0.6 * 1.2
        assert node.score <= max(raw.score, 0.02) * 0.6 * 1.2 + 1e-12

    world.alive["memory"] = False
    run(world, 0.1, start_s=1.0)
    assert not [n for n in world.candidates if n.source == "memory"]

    world.alive["memory"] = True
    world.add_to_blacklist((9.0, 3.2))
    run(world, 0.1, start_s=1.1)
    assert 5 not in {n.node_id for n in world.candidates if n.source == "memory"}


def test_frontier_scores_follow_a_changed_grid():
    # the costmap term is kept between grid updates: a new grid must reach the frontiers' scores
    world = room_world()
    run(world, 1.0)
    before = {n.node_id: n.score for n in world.candidates if n.source == "frontier"}
    assert world.occupancy is not None
    grid = world.occupancy.copy()
    for node in world.frontier_nodes:  # an obstacle next to every frontier raises its cost
        row, col = round(node.position[1] / RES), round(node.position[0] / RES)
        grid[row - 1 : row + 2, col + 10 : col + 13] = 100
    world.set_occupancy(grid, RES, (0.0, 0.0))
    run(world, 0.1, start_s=1.0)
    after = {n.node_id: n.score for n in world.candidates if n.source == "frontier"}
    lower = [i for i in before.keys() & after.keys() if after[i] < before[i]]
    assert lower, "frontiers next to new obstacles score lower"


def test_detections_in_well_observed_places_are_suppressed_unless_confident():
    world = room_world()
    # Two tracks 1 m ahead of the robot, 0.6 m apart (separate tracks), raw confidence 0.7 and 0.85.
    observations = [
        DetectionObservation(0, (2.0, 3.3, 0.5), 0.7),
        DetectionObservation(1, (2.0, 2.7, 0.5), 0.85),
    ]
    world.add_detections(observations, 0.0, soft_threshold=0.6)
    run(world, 0.5)
    assert {n.s_det for n in world.detection_nodes} == {0.7, 0.85}
    # The robot keeps looking: after 10 s (about 95 decayed increments of 0.015 * 0.85 on the axis,
    # 1.2 in total) the place counts as sufficiently observed.
    t = run(world, 10.0, start_s=0.5)
    assert world.relevance["detection"].lookup(np.array([[2.0, 3.3]]))[0] >= 1.0
    # Detected again, both stay above the soft threshold for a sustained second; only the confident one
    # is let through, and only it may be approached. (Suppression is re-checked for tracks in view.)
    for k in range(5):
        world.add_detections(observations, t + 0.3 * k, soft_threshold=0.6)
    world.update(t + 1.2)
    assert [n.s_det for n in world.detection_nodes] == [0.85]
    track = world.detection_candidate(t + 1.2, hard_threshold=0.8)
    assert track is not None and track.s_det == pytest.approx(0.85)
    assert all(world.detections.is_sustained(tr, t + 1.2) for tr in world.detections.tracks.values())


def test_unobserved_nodes_in_sight_respect_the_horizon_and_walls():
    world = room_world(20.0, 6.0)
    world.set_memory_nodes(
        [
            memory_node(i, xyz, 0.5)
            for i, xyz in ((1, (5.0, 3.0, 0.5)), (2, (15.0, 3.0, 0.5)), (3, (1.0, 5.0, 0.5)))
        ]
    )
    assert world.occupancy is not None
    world.occupancy[80:, 10:30] = 100  # a wall between the robot and node 3
    world.set_occupancy(world.occupancy.copy(), RES, (0.0, 0.0))
    world.update(0.1)  # no similarity yet: nothing is observed
    in_sight = {n.node_id for n in world.unobserved_in_sight() if n.source == "memory"}
    assert in_sight == {1}  # node 2 is 14 m away (horizon 7 m), node 3 is behind the wall


def test_a_memory_nodes_confidence_weighs_its_candidate_and_its_support_of_detections():
    world = room_world()
    world.set_memory_nodes([memory_node(5, (9.0, 3.0, 0.5), 0.9, confidence=0.5)])
    run(world, 1.0)
    (candidate,) = [n for n in world.candidates if n.source == "memory"]
    assert candidate.score == pytest.approx(0.4 * 0.9 * 0.5)  # eq. 32 on score * confidence
    assert candidate.confidence == 0.5
    xy = np.array([[9.0, 3.0]])
    _, s_mem_half, _ = world.fuse_detections(xy, np.array([0.5]))
    world.set_memory_nodes([memory_node(5, (9.0, 3.0, 0.5), 0.9)])
    _, s_mem_full, _ = world.fuse_detections(xy, np.array([0.5]))
    assert s_mem_half[0] == pytest.approx(0.5 * s_mem_full[0])  # eq. 37 on score * confidence


def test_goal_for_a_memory_node_is_an_approach_pose():
    world = room_world()
    world.set_memory_nodes([memory_node(5, (6.0, 3.0, 0.5), 0.9)])
    goal = world.goal_for(world.memory_nodes[0])
    assert 0.6 <= math.dist((goal.x_m, goal.y_m), (6.0, 3.0)) <= 1.0
    assert goal.x_m < 6.0

"""The core's typed inputs and their one conversion from the wire schemas."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.common.schemas import GraphNode, Header, MemoryReply, NodeArray, Pose, Similarity
from sage.services.coordinator.observations import (
    DetectionObservation,
    SimilarityObservation,
    detections_from_wire,
    memory_nodes_from_wire,
    similarity_from_wire,
)


@pytest.mark.parametrize("yaw", [0.0, 0.4, math.pi / 2, -2.5, math.pi])
def test_a_level_camera_reports_its_own_position_and_heading(yaw: float) -> None:
    sample = SimilarityObservation.facing([0.3], 2.0, -1.0, yaw, 5.0)
    x, y, heading = sample.camera_xy_yaw
    assert (x, y) == (2.0, -1.0)
    assert math.isclose(math.cos(heading), math.cos(yaw), abs_tol=1e-12)
    assert math.isclose(math.sin(heading), math.sin(yaw), abs_tol=1e-12)
    assert np.isclose(np.linalg.det(sample.T_map_cam[:3, :3]), 1.0)


def test_similarity_from_wire_keeps_values_prompts_stamp_and_heading() -> None:
    facing = SimilarityObservation.facing([0.2, 0.3], 1.0, 2.0, 0.7, 3.5)
    msg = Similarity(
        header=Header(stamp_s=3.5),
        task_id="t",
        prompts=["bed", "a bedroom"],
        values=[0.2, 0.3],
        camera_pose=Pose.from_matrix(facing.T_map_cam),
        frame_seq=4,
    )
    sample = similarity_from_wire(msg)
    assert sample.prompts == ("bed", "a bedroom") and sample.stamp_s == 3.5
    assert sample.values.tolist() == [0.2, 0.3]
    assert np.allclose(sample.camera_xy_yaw, (1.0, 2.0, 0.7))


def test_detections_from_wire_use_the_instance_id_and_confidence() -> None:
    nodes = [
        GraphNode(id=7, position=(1.0, 2.0, 0.5), score=0.8, source="detection", instance_id=3),
        GraphNode(id=0, position=(4.0, 2.0, 0.5), score=0.4, source="detection"),
    ]
    observations = detections_from_wire(NodeArray(header=Header(), nodes=nodes))
    assert observations == [
        DetectionObservation(3, (1.0, 2.0, 0.5), 0.8),
        DetectionObservation(0, (4.0, 2.0, 0.5), 0.4),
    ]


def test_memory_nodes_from_wire_are_unobserved_memory_nodes() -> None:
    reply = MemoryReply(
        prompt="bed", nodes=[GraphNode(id=2, position=(1.0, 1.0, 0.4), score=0.6, source="memory")]
    )
    (node,) = memory_nodes_from_wire(reply)
    assert (node.node_id, node.position, node.score, node.source, node.observed) == (
        2,
        (1.0, 1.0, 0.4),
        0.6,
        "memory",
        False,
    )


def test_memory_nodes_from_wire_carry_the_memorys_confidence() -> None:
    nodes = [
        GraphNode(id=0, position=(1.0, 1.0, 0.4), score=0.6, source="memory", confidence=0.3),
        GraphNode(id=1, position=(2.0, 1.0, 0.4), score=0.6, source="memory"),
    ]
    confidences = [n.confidence for n in memory_nodes_from_wire(MemoryReply(prompt="bed", nodes=nodes))]
    assert confidences == [0.3, 1.0]


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: SimilarityObservation(np.array([]), np.eye(4), 1.0), "non-empty 1D array"),
        (lambda: SimilarityObservation(np.array([0.2]), np.eye(3), 1.0), "finite 4x4"),
        (lambda: SimilarityObservation(np.array([0.2]), np.eye(4), math.nan), "stamp_s must be finite"),
        (lambda: DetectionObservation(1, (0.0, math.inf, 0.0), 0.5), "3 finite numbers"),
        (lambda: DetectionObservation(1, (0.0, 0.0, 0.0), -0.1), r"in \[0, 1\]"),
    ],
)
def test_malformed_observations_say_what_is_wrong(build, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        build()

"""The detector's results as wire messages: the one conversion both run modes use.

The Zenoh adapter publishes :func:`nodes_message` on ``detector/nodes``; the synchronous runner builds
the same message and hands it to the coordinator's ``detections_from_wire``, so a detection node takes
the same path (and the same validation) to the coordinator in either mode (DESIGN.md rule 2).
"""

from __future__ import annotations

from sage.common.schemas import GraphNode, Header, NodeArray

from .core import DetectionResult


def nodes_message(
    result: DetectionResult, header: Header, task_id: str, prompt: str, frame_seq: int
) -> NodeArray:
    """The detection graph nodes of one frame (id and instance id: the node's per-frame instance)."""
    nodes = [
        GraphNode(
            id=n.instance_id,
            position=(float(n.centroid[0]), float(n.centroid[1]), float(n.centroid[2])),
            score=float(n.confidence),
            source="detection",
            instance_id=n.instance_id,
            n_points=n.n_points,
            s_det=float(n.confidence),
        )
        for n in result.nodes
    ]
    return NodeArray(header=header, task_id=task_id, prompt=prompt, nodes=nodes, frame_seq=frame_seq)

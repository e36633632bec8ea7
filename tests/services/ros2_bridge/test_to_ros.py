"""Our search state as ROS messages (markers, JSON strings) and search requests from a ROS string."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sage.common.ros2.types import deserialize, serialize
from sage.common.schemas import GraphNode, Header, NodeArray, Pose, SearchMap, SearchResult
from sage.common.schemas.search import SearchOutcome
from sage.services.ros2_bridge.rejection import RosInputError
from sage.services.ros2_bridge.to_ros import (
    json_string,
    node_markers,
    result_payload,
    search_request,
    target_markers,
    value_map_grid,
)

MARKERS = "visualization_msgs/msg/MarkerArray"
GRID = "nav_msgs/msg/OccupancyGrid"


def test_nodes_become_spheres_with_score_labels_after_a_clear_of_their_namespace() -> None:
    nodes = NodeArray(
        header=Header(stamp_s=12.5),
        nodes=[
            GraphNode(id=3, position=(1.0, 2.0, 0.5), score=0.5, source="detection"),
            GraphNode(id=7, position=(-1.0, 0.0, 0.2), score=1.0, source="detection"),
        ],
    )
    array = deserialize(
        serialize(node_markers(nodes, "map", 0.25, "detector"), MARKERS), MARKERS
    )  # a complete CDR message
    clears = [m for m in array.markers if m.action == 3]  # DELETEALL, every source of the prefix
    assert sorted(m.ns for m in clears) == sorted(
        f"detector/{s}{suffix}" for s in ("detection", "memory", "frontier") for suffix in ("", "_scores")
    )
    spheres = [m for m in array.markers if m.ns == "detector/detection" and m.action == 0]
    assert [(m.id, m.type, m.pose.position.x, m.scale.x) for m in spheres] == [
        (3, 2, 1.0, 0.25),
        (7, 2, -1.0, 0.25),
    ]
    assert [round(m.color.a, 3) for m in spheres] == [0.65, 1.0]
    labels = [m for m in array.markers if m.ns == "detector/detection_scores" and m.action == 0]
    assert [(m.text, m.type, m.pose.position.z) for m in labels] == [("0.50", 9, 0.75), ("1.00", 9, 0.45)]
    assert {m.header.frame_id for m in array.markers} == {"map"}
    assert array.markers[0].header.stamp.sec == 12 and array.markers[0].header.stamp.nanosec == 500_000_000


def test_the_value_map_is_an_occupancy_grid_in_percent_unknown_where_never_observed() -> None:
    value = np.array([[0.0, 0.25], [0.5, 1.0], [0.126, 0.0]], dtype=np.float32)
    confidence = np.array([[0.0, 1.0], [0.5, 0.2], [1.0, 0.0]], dtype=np.float32)
    search_map = SearchMap(
        header=Header(stamp_s=3.0), task_id="t1", prompt="a bed", resolution_m=0.05,
        origin_xy=(-2.0, 1.5), value=value, confidence=confidence,
    )  # fmt: skip
    grid = deserialize(serialize(value_map_grid(search_map, "map"), GRID), GRID)
    assert (grid.info.width, grid.info.height, grid.info.resolution) == (2, 3, pytest.approx(0.05))
    assert (grid.info.origin.position.x, grid.info.origin.position.y) == (-2.0, 1.5)
    assert grid.header.frame_id == "map" and grid.header.stamp.sec == 3
    assert list(grid.data) == [-1, 25, 50, 100, 13, -1]  # row-major from the origin cell, as ours


def _result(outcome: SearchOutcome, target: tuple[float, float, float] | None) -> SearchResult:
    return SearchResult(
        task_id="t1", prompt="a bed", outcome=outcome, start_pose=Pose(), final_pose=Pose(),
        target_position=target, path_length_m=4.0, elapsed_s=30.0,
    )  # fmt: skip


def test_a_found_target_is_a_labelled_red_sphere_and_not_found_only_clears() -> None:
    found = target_markers(_result("found", (2.0, 3.0, 0.4)), "map", 1.0, 0.25).markers
    assert [(m.ns, m.action) for m in found] == [
        ("target", 3),
        ("target_label", 3),
        ("target", 0),
        ("target_label", 0),
    ]
    assert (found[2].color.r, found[2].scale.x, found[3].text) == (1.0, 0.5, "a bed")
    assert [m.action for m in target_markers(_result("not_found", None), "map", 1.0, 0.25).markers] == [3, 3]


def test_results_travel_as_json_without_their_picture() -> None:
    payload = json.loads(json_string(result_payload(_result("found", (2.0, 3.0, 0.4)))).data)
    assert payload["outcome"] == "found" and payload["target_position"] == [2.0, 3.0, 0.4]
    assert "image" not in payload


def test_a_search_request_is_a_prompt_or_a_json_object() -> None:
    assert search_request("  a bed ").prompt == "a bed"
    request = search_request('{"prompt": "a sofa", "time_limit_s": 60}')
    assert (request.prompt, request.time_limit_s) == ("a sofa", 60.0)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "prompt: Value error, a prompt must not be empty"),
        ('{"prompt": "a bed", "time_limit": 5}', "time_limit: Extra inputs are not permitted"),
        ('{"prompt": ', "not valid JSON"),
    ],
)
def test_bad_search_requests_are_refused_in_one_line(text: str, match: str) -> None:
    with pytest.raises(RosInputError, match=match) as exc:
        search_request(text)
    assert exc.value.label == "request" and "\n" not in str(exc.value)

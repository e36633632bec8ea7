"""Our search's state as ROS messages for RViz or Foxglove, and search requests from ``ros2 topic pub``.

Graph nodes become spheres (one namespace per source: detection, memory, frontier), sized by
``marker_scale_m``, opaque in proportion to their score, with their score as text above them; the
found target is a larger red sphere labelled with its prompt. Each array starts with a DELETEALL of
its namespace, so nodes that disappeared leave no stale sphere behind. Status and results travel as
JSON in std_msgs/String, the form a shell or a Python script reads most easily.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from pydantic import ValidationError

from sage.common.ros2.types import msg_class, time_from_s
from sage.common.schemas import NodeArray, SearchMap, SearchRequest, SearchResult, SearchStatus
from sage.services.ros2_bridge.rejection import RosInputError

SOURCE_COLOURS: dict[str, tuple[float, float, float]] = {
    "detection": (1.0, 0.55, 0.0),
    "memory": (0.2, 0.4, 1.0),
    "frontier": (0.1, 0.8, 0.3),
}
TARGET_COLOUR = (1.0, 0.0, 0.0)
TEXT_HEIGHT_FRACTION = 0.6
"""Text size as a fraction of the sphere's diameter."""


def _marker(ns: str, marker_id: int, kind: str, frame: str, stamp_s: float, **fields: Any) -> Any:
    Marker: Any = msg_class("visualization_msgs/msg/Marker")
    x, y, z = fields.pop("position", (0.0, 0.0, 0.0))
    r, g, b, a = fields.pop("rgba", (1.0, 1.0, 1.0, 1.0))
    size = fields.pop("size", 1.0)
    return Marker(
        header=msg_class("std_msgs/msg/Header")(stamp=time_from_s(stamp_s), frame_id=frame),
        ns=ns,
        id=marker_id,
        type=getattr(Marker, kind),
        action=fields.pop("action", Marker.ADD),
        pose=msg_class("geometry_msgs/msg/Pose")(
            position=msg_class("geometry_msgs/msg/Point")(x=x, y=y, z=z),
            orientation=msg_class("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=0.0, w=1.0),
        ),
        scale=msg_class("geometry_msgs/msg/Vector3")(x=size, y=size, z=size),
        color=msg_class("std_msgs/msg/ColorRGBA")(r=r, g=g, b=b, a=a),
        lifetime=msg_class("builtin_interfaces/msg/Duration")(sec=0, nanosec=0),
        frame_locked=False,
        points=[],
        colors=[],
        texture_resource="",
        texture=msg_class("sensor_msgs/msg/CompressedImage")(
            header=msg_class("std_msgs/msg/Header")(stamp=time_from_s(0.0), frame_id=""),
            format="",
            data=_empty_bytes(),
        ),
        uv_coordinates=[],
        text=fields.pop("text", ""),
        mesh_resource="",
        mesh_file=msg_class("visualization_msgs/msg/MeshFile")(filename="", data=_empty_bytes()),
        mesh_use_embedded_materials=False,
    )


def _empty_bytes() -> np.ndarray:
    return np.zeros(0, dtype=np.uint8)


def node_markers(nodes: NodeArray, frame: str, scale_m: float, prefix: str) -> Any:
    """visualization_msgs/MarkerArray of one node array: a sphere and a score label per node.

    Namespaces are ``PREFIX/SOURCE`` (and ``PREFIX/SOURCE_scores``), so the detector's nodes
    (``detector/``) and the search's weighed nodes (``search/``) can be shown and hidden apart; every
    namespace of the prefix is cleared first, so a node that disappeared leaves no sphere behind.
    """
    Marker: Any = msg_class("visualization_msgs/msg/Marker")
    stamp = nodes.header.stamp_s
    markers = []
    for source in SOURCE_COLOURS:
        for ns in (f"{prefix}/{source}", f"{prefix}/{source}_scores"):
            markers.append(_marker(ns, 0, "SPHERE", frame, stamp, action=Marker.DELETEALL))
    for node in nodes.nodes:
        r, g, b = SOURCE_COLOURS[node.source]
        x, y, z = node.position
        markers.append(
            _marker(
                f"{prefix}/{node.source}", node.id, "SPHERE", frame, stamp,
                position=(x, y, z), rgba=(r, g, b, 0.3 + 0.7 * node.score), size=scale_m,
            )
        )  # fmt: skip
        markers.append(
            _marker(
                f"{prefix}/{node.source}_scores", node.id, "TEXT_VIEW_FACING", frame, stamp,
                position=(x, y, z + scale_m), rgba=(1.0, 1.0, 1.0, 1.0),
                size=scale_m * TEXT_HEIGHT_FRACTION, text=f"{node.score:.2f}",
            )
        )  # fmt: skip
    return msg_class("visualization_msgs/msg/MarkerArray")(markers=markers)


def target_markers(result: SearchResult, frame: str, stamp_s: float, scale_m: float) -> Any:
    """The found target of a search as a red sphere labelled with its prompt (empty: nothing found)."""
    Marker: Any = msg_class("visualization_msgs/msg/Marker")
    markers = [
        _marker(ns, 0, "SPHERE", frame, stamp_s, action=Marker.DELETEALL) for ns in ("target", "target_label")
    ]
    if result.outcome == "found" and result.target_position is not None:
        x, y, z = result.target_position
        size = 2.0 * scale_m
        markers.append(
            _marker(
                "target",
                0,
                "SPHERE",
                frame,
                stamp_s,
                position=(x, y, z),
                rgba=(*TARGET_COLOUR, 0.9),
                size=size,
            )
        )
        markers.append(
            _marker(
                "target_label", 0, "TEXT_VIEW_FACING", frame, stamp_s,
                position=(x, y, z + size), rgba=(1.0, 1.0, 1.0, 1.0), size=scale_m, text=result.prompt,
            )
        )  # fmt: skip
    return msg_class("visualization_msgs/msg/MarkerArray")(markers=markers)


def value_map_grid(search_map: SearchMap, frame: str) -> Any:
    """nav_msgs/OccupancyGrid of a search's value map: the value as 0..100, -1 where confidence is 0.

    RViz's "costmap" colour scheme then shows where the search expects the target; our grid and ROS's
    share the layout (row-major from the origin cell), so only the values change.
    """
    cells = np.rint(search_map.value * 100.0).astype(np.int8)
    cells[search_map.confidence <= 0.0] = -1
    rows, cols = cells.shape
    x, y = search_map.origin_xy
    return msg_class("nav_msgs/msg/OccupancyGrid")(
        header=msg_class("std_msgs/msg/Header")(stamp=time_from_s(search_map.header.stamp_s), frame_id=frame),
        info=msg_class("nav_msgs/msg/MapMetaData")(
            map_load_time=time_from_s(search_map.header.stamp_s),
            resolution=search_map.resolution_m,
            width=cols,
            height=rows,
            origin=msg_class("geometry_msgs/msg/Pose")(
                position=msg_class("geometry_msgs/msg/Point")(x=x, y=y, z=0.0),
                orientation=msg_class("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=0.0, w=1.0),
            ),
        ),
        data=cells.reshape(-1),
    )


def json_string(payload: dict[str, Any]) -> Any:
    """A std_msgs/String holding ``payload`` as JSON."""
    return msg_class("std_msgs/msg/String")(data=json.dumps(payload, separators=(",", ":")))


def status_payload(status: SearchStatus) -> dict[str, Any]:
    return status.model_dump(mode="json")


def result_payload(result: SearchResult) -> dict[str, Any]:
    """The result without its picture (a PNG does not belong in a JSON string)."""
    return result.model_dump(mode="json", exclude={"image"})


def search_request(text: str) -> SearchRequest:
    """A search request from a std_msgs/String: a bare prompt, or a JSON object of SearchRequest fields."""
    text = text.strip()
    try:
        if text.startswith("{"):
            return SearchRequest.model_validate(json.loads(text))
        return SearchRequest(prompt=text)
    except json.JSONDecodeError as exc:
        raise RosInputError("request", f"search request is not valid JSON: {exc.msg} at {exc.pos}") from exc
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        where = ".".join(str(p) for p in err["loc"]) or "request"
        raise RosInputError("request", f"search request refused: {where}: {err['msg']}") from exc

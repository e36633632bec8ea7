"""Zenoh adapter of the ROS 2 bridge (``sage run ros2-bridge``): a ROS 2 robot in the simulator's place.

ROS 2 traffic is read and written on the same Zenoh network as our own keys, through
:mod:`sage.common.ros2` (rmw_zenoh's keys, or zenoh-bridge-ros2dds's, by ``ros.convention``): no
ROS installation is needed. In: colour, depth, camera info, TF, the map and optionally odometry; out
on our keys: ``sensors/rgbd``, ``state/pose`` and ``map/occupancy``, exactly what the simulator
publishes. ``nav/goto``, ``nav/spin`` and ``nav/cancel`` are served through Nav2's action servers
(:mod:`.navigation`). Out to ROS: graph nodes and the found target as markers, the search status
and results as JSON strings; a prompt on ``topics.search_request`` starts a search.

Requests to the coordinator (start a search, fetch a result) run on one worker thread, never on a
Zenoh callback thread, which must not block on a query.
"""

from __future__ import annotations

import logging
import queue
import threading
from typing import Any, ClassVar

from sage.common.config import ServiceSettings
from sage.common.errors import ErrorCode, RpcError
from sage.common.ros2.actions import ActionClient
from sage.common.ros2.keys import Qos, normalize_namespace
from sage.common.ros2.node import Ros2Node
from sage.common.schemas import (
    Ack,
    NavCancel,
    NavGoal,
    NavResult,
    NavSpin,
    NodeArray,
    SearchAccepted,
    SearchMap,
    SearchRequest,
    SearchResult,
    SearchStatus,
    TaskRef,
)
from sage.common.service import Service
from sage.services.ros2_bridge.config import Ros2BridgeConfig
from sage.services.ros2_bridge.core import BridgeCore
from sage.services.ros2_bridge.navigation import NAVIGATE, SPIN, BasePose, NavBridge
from sage.services.ros2_bridge.rejection import RosInputError
from sage.services.ros2_bridge.to_ros import (
    json_string,
    node_markers,
    result_payload,
    search_request,
    status_payload,
    target_markers,
    value_map_grid,
)

log = logging.getLogger(__name__)

LATCHED = Qos(depth=1, transient_local=True)
"""/tf_static and /map are TRANSIENT_LOCAL in ROS 2: a late subscriber still gets them."""


class Ros2BridgeService(Service[Ros2BridgeConfig]):
    name: ClassVar[str] = "ros2-bridge"
    config_model: ClassVar[type[ServiceSettings]] = Ros2BridgeConfig

    def on_configure(self) -> None:
        cfg = self.config
        self.core = BridgeCore(cfg, self._reject, self._drop)
        self._rejections: dict[tuple[str, str], int] = {}
        self._count_lock = threading.Lock()
        self._published = {"rgbd": 0, "pose": 0, "occupancy": 0}
        if self.session is None:
            raise RuntimeError("ros2-bridge: configured without a Zenoh session")
        keys = cfg.ros.keys()
        self._node = Ros2Node(self.session, keys, cfg.ros.node_name, normalize_namespace(cfg.ros.namespace))
        self.nav = NavBridge(
            ActionClient(self._node, cfg.actions.navigate_to_pose, NAVIGATE),
            ActionClient(self._node, cfg.actions.spin, SPIN),
            cfg.actions,
            cfg.frames.map,
            self._current_pose,
        )
        self._jobs: queue.Queue[tuple[str, Any]] = queue.Queue(maxsize=cfg.search_queue)
        self._results_wanted: set[str] = set()
        self._results_done: set[str] = set()
        self._results_lock = threading.Lock()
        self._worker_stop = threading.Event()
        self._status_stamp = 0.0
        self._worker = threading.Thread(target=self._work, name="ros2-bridge-requests", daemon=True)
        self._subscribe_ros()
        topics = cfg.topics
        self._ros_markers = self._node.publisher(topics.markers, "visualization_msgs/msg/MarkerArray")
        self._ros_status = self._node.publisher(topics.status, "std_msgs/msg/String")
        self._ros_value_map = self._node.publisher(topics.value_map, "nav_msgs/msg/OccupancyGrid")
        self._ros_result = self._node.publisher(topics.search_result, "std_msgs/msg/String")
        ports = self.ports
        self._pub_rgbd = ports.publisher("rgbd")
        self._pub_pose = ports.publisher("pose")
        self._pub_map = ports.publisher("occupancy")
        ports.serve("goto", self._goto)
        ports.serve("spin", self._spin)
        ports.serve("cancel", self._cancel)
        ports.subscribe("status", self._on_status)
        ports.subscribe("detections", self._on_detector_nodes)
        ports.subscribe("search_nodes", self._on_search_nodes)
        ports.subscribe("search_map", self._on_search_map)
        self._start_search = ports.client("search_start", SearchRequest, SearchAccepted)
        self._fetch_result = ports.client("search_result", TaskRef, SearchResult)

    def _subscribe_ros(self) -> None:
        cfg, core, node = self.config, self.core, self._node
        topics = cfg.topics

        def on_error(stream: str) -> Any:
            return lambda reason: self._reject(stream, "decode", reason)

        if cfg.camera.color_transport == "compressed":
            compressed = f"{topics.color}/compressed"
            node.subscribe(
                compressed,
                "sensor_msgs/msg/CompressedImage",
                lambda m: core.add_image("compressed", m),
                on_error("color"),
            )
        else:
            node.subscribe(
                topics.color, "sensor_msgs/msg/Image", lambda m: core.add_image("color", m), on_error("color")
            )
        node.subscribe(
            topics.depth, "sensor_msgs/msg/Image", lambda m: core.add_image("depth", m), on_error("depth")
        )
        node.subscribe(
            topics.camera_info,
            "sensor_msgs/msg/CameraInfo",
            lambda m: core.add_image("camera_info", m),
            on_error("camera_info"),
        )
        if cfg.truth:
            node.subscribe(
                topics.instance_ids,
                "sensor_msgs/msg/Image",
                lambda m: core.add_image("instance_ids", m),
                on_error("instance_ids"),
            )
            node.subscribe(
                topics.instance_labels, "std_msgs/msg/String", core.add_labels, on_error("instance_labels")
            )
        node.subscribe(topics.tf, "tf2_msgs/msg/TFMessage", lambda m: core.add_tf(m, False), on_error("tf"))
        node.subscribe(
            topics.tf_static,
            "tf2_msgs/msg/TFMessage",
            lambda m: core.add_tf(m, True),
            on_error("tf_static"),
            LATCHED,
        )
        node.subscribe(topics.map, "nav_msgs/msg/OccupancyGrid", core.add_map, on_error("map"), LATCHED)
        if cfg.pose_source == "odom":
            node.subscribe(topics.odom, "nav_msgs/msg/Odometry", core.add_odometry, on_error("odom"))
        node.subscribe(
            topics.search_request, "std_msgs/msg/String", self._on_search_request, on_error("search")
        )

    def on_activate(self) -> None:
        self._worker.start()
        self.add_loop("frames", self.config.frame_rate_hz, self._publish_frames)
        self.add_loop("pose", self.config.pose_rate_hz, self._publish_pose_and_map)

    def on_deactivate(self) -> None:
        self.nav.close()
        self._worker_stop.set()
        self._worker.join(timeout=2.0)
        self._node.close()

    def health_detail(self) -> dict[str, object]:
        return {
            "published": dict(self._published),
            "tf_frames": len(self.core.tf.frames),
            "dropped": dict(self.core.dropped),
            "rejected": sum(self._rejections.values()),
        }

    # -- counting --------------------------------------------------------------------------------------
    def _reject(self, stream: str, label: str, reason: str) -> None:
        """Count a refused ROS message; log the 1st, 10th, 100th... of each (stream, label)."""
        self.metrics.message_rejected(f"ros2/{stream}", label)
        with self._count_lock:
            count = self._rejections.get((stream, label), 0) + 1
            self._rejections[stream, label] = count
        if count == 1 or str(count).rstrip("0") == "1":
            log.warning("refused ROS %s message (%d so far): %s", stream, count, reason)

    def _drop(self, stream: str, reason: str) -> None:
        self.metrics.frame_dropped(f"ros2/{stream}/{reason}")

    # -- loops -----------------------------------------------------------------------------------------
    def _publish_frames(self) -> None:
        with self.metrics.stage("convert_frames"):
            frames = self.core.frames()
        for frame in frames:
            self._pub_rgbd(frame)
            self._published["rgbd"] += 1

    def _publish_pose_and_map(self) -> None:
        pose = self.core.base_pose()
        if pose is not None:
            x, y, _ = pose.pose.position
            self.nav.observe_pose(x, y)
            self._pub_pose(pose)
            self._published["pose"] += 1
        grid = self.core.occupancy()
        if grid is not None:
            self._pub_map(grid)
            self._published["occupancy"] += 1

    # -- navigation ------------------------------------------------------------------------------------
    def _current_pose(self) -> BasePose | None:
        """The base pose as of now (not the last published one): goals and path ends need the newest."""
        found = self.core.base_transform()
        if found is None:
            return None
        t_map_base = found[1]
        return float(t_map_base.translation[0]), float(t_map_base.translation[1]), t_map_base.yaw

    def _goto(self, goal: NavGoal) -> NavResult:
        return self.nav.goto(goal)

    def _spin(self, spin: NavSpin) -> NavResult:
        return self.nav.spin(spin)

    def _cancel(self, request: NavCancel) -> Ack:
        return self.nav.cancel(request.request_id)

    # -- the search, to and from ROS -------------------------------------------------------------------
    def _on_status(self, status: SearchStatus) -> None:
        self._ros_status.publish(json_string(status_payload(status)))
        self._status_stamp = status.header.stamp_s  # a result has no header: it is drawn at this time
        task = status.task_id
        if not task or status.outcome == "running":
            return
        with self._results_lock:  # one fetch per ended search, retried by the next status until it works
            if task in self._results_done or task in self._results_wanted:
                return
            self._results_wanted.add(task)
        if not self._enqueue("result", task):
            with self._results_lock:
                self._results_wanted.discard(task)

    def _on_detector_nodes(self, nodes: NodeArray) -> None:
        self._publish_markers(nodes, "detector")

    def _on_search_nodes(self, nodes: NodeArray) -> None:
        self._publish_markers(nodes, "search")

    def _publish_markers(self, nodes: NodeArray, prefix: str) -> None:
        self._ros_markers.publish(
            node_markers(nodes, self.config.frames.map, self.config.marker_scale_m, prefix)
        )

    def _on_search_map(self, search_map: SearchMap) -> None:
        self._ros_value_map.publish(value_map_grid(search_map, self.config.frames.map))

    def _on_search_request(self, msg: Any) -> None:
        try:
            request = search_request(str(msg.data))
        except RosInputError as exc:
            self._reject("search", exc.label, str(exc))
            self._ros_result.publish(json_string({"outcome": "rejected", "reason": str(exc)}))
            return
        self._enqueue("start", request)

    def _enqueue(self, job: str, payload: Any) -> bool:
        """Hand a job to the worker; False (refused, counted) when ``search_queue`` jobs already wait."""
        try:
            self._jobs.put_nowait((job, payload))
        except queue.Full:
            self._reject("search", "busy", f"{self.config.search_queue} requests already wait (search_queue)")
            return False
        return True

    def _work(self) -> None:
        while not self._worker_stop.is_set():
            try:
                job, payload = self._jobs.get(timeout=0.5)
            except queue.Empty:
                continue
            if job == "start":
                self._run_start(payload)
            else:
                self._run_result(payload)

    def _run_start(self, request: SearchRequest) -> None:
        try:
            task_id = self._start_search(request, timeout_s=10.0).task_id
        except RpcError as exc:
            self._ros_result.publish(
                json_string({"prompt": request.prompt, "outcome": "rejected", "reason": exc.message})
            )
            return
        log.info("search %s for %r started from ROS", task_id, request.prompt)

    def _run_result(self, task_id: str) -> None:
        try:
            result = self._fetch_result(TaskRef(task_id=task_id), timeout_s=10.0)
        except RpcError as exc:
            with self._results_lock:
                self._results_wanted.discard(task_id)  # the next status asks again
            if exc.code != ErrorCode.NOT_READY:
                log.warning("could not fetch the result of search %s: %s", task_id, exc)
            return
        with self._results_lock:
            self._results_done.add(task_id)
            self._results_wanted.discard(task_id)
        self._ros_result.publish(json_string(result_payload(result)))
        self._ros_markers.publish(
            target_markers(result, self.config.frames.map, self._status_stamp, self.config.marker_scale_m)
        )

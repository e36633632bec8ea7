"""``sage demo``: the main job. A generated home, every service as its own process over Zenoh, a
multi-object search, each query judged against the simulator's ground truth.

Results come from the simulator's perception sensor models (DESIGN.md section 5.3): they say how the
method behaves in this simulator, not how BLIP-2 or YOLO-E would perform on real images.
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sage.common.config import ZenohConfig, env_prefix
from sage.common.errors import RpcError
from sage.common.scene import MeshData, Scene, save_scene
from sage.common.schemas import Empty, ImageSet, PoseStamped, SearchRequest, SearchStatus
from sage.common.transport import Transport, free_tcp_port, open_session
from sage.evaluation.judge import QueryJudgement, judge_search
from sage.evaluation.targets import TargetMapping, resolve_target, target_vocabulary
from sage.launcher import start_stack
from sage.scenes.drawing import save_top_down
from sage.scenes.generator import generate_scene
from sage.search_client import SearchClient, progress_line
from sage.services.coordinator.config import CoordinatorConfig
from sage.services.detector.config import DetectorConfig
from sage.services.memory.config import MemoryConfig
from sage.services.scorer.config import ScorerConfig
from sage.services.sim.config import SimConfig
from sage.services.sim.core import SimCore
from sage.stack import load_scene_dir

log = logging.getLogger(__name__)

SERVICES = ("sim", "scorer", "detector", "memory", "coordinator")
ROBOT_SIDES: dict[str, tuple[str, ...]] = {"sim": ("sim",), "ros2": ("robot-double", "ros2-bridge")}
"""What stands for the robot: the simulator service on SAGE's keys, or (``--via ros2``) the ROS 2 robot
double with the bridge, so that every sensor message and navigation goal crosses ROS 2's wire formats."""
ROS2_BRIDGE_ENV = {"SAGE_ROS2_BRIDGE__TRUTH": "true"}
"""The bridge forwards the double's instance-segmentation topics to the sim perception models."""
PREFERRED_TARGETS = (
    "bed",
    "toilet",
    "sofa",
    "refrigerator",
    "tv",
    "chair",
    "sink",
    "bathtub",
    "oven",
    "plant",
)


@dataclass
class DemoReport:
    scene: str
    via: str = "sim"
    queries: list[dict[str, Any]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        judged = [q["judgement"] for q in self.queries]
        n = max(1, len(judged))
        return {
            "scene": self.scene,
            "via": self.via,
            "label": "results of the simulator's perception sensor models, not of BLIP-2 or YOLO-E",
            "queries": self.queries,
            "success_rate": sum(j["success"] for j in judged) / n,
            "success_rate_thesis": sum(j["success_thesis"] for j in judged) / n,
            "spl": sum(j["spl"] for j in judged) / n,
        }


def demo_services(via: str) -> tuple[str, ...]:
    """The processes of the demo's stack when the robot is reached ``via`` sim or ros2."""
    if via not in ROBOT_SIDES:
        raise ValueError(f"via must be one of {', '.join(ROBOT_SIDES)}, got {via!r}")
    return (*ROBOT_SIDES[via], *SERVICES[1:])


def time_scale_env(time_scale: float, simulator: str = "sim") -> dict[str, str]:
    """Run sim time ``time_scale`` times faster than the wall clock, with every loop rate scaled alike.

    The sim's own rates are in sim time; the other services' rates are wall rates, so they are
    multiplied to keep the same work per sim second (the coordinator's clock is sim time already).
    """
    defaults = {
        "SAGE_SCORER__RATE_HZ": ScorerConfig().rate_hz,
        "SAGE_DETECTOR__RATE_HZ": DetectorConfig().rate_hz,
        "SAGE_MEMORY__INTEGRATE_RATE_HZ": MemoryConfig().integrate_rate_hz,
        "SAGE_COORDINATOR__COORDINATOR__TICK_RATE_HZ": CoordinatorConfig().tick_rate_hz,
    }
    env = {name: str(rate * time_scale) for name, rate in defaults.items()}
    env[env_prefix(simulator) + "TIME_SCALE"] = str(time_scale)
    return env


def pick_targets(scene: Scene, count: int) -> list[str]:
    """The first ``count`` preferred categories present in the scene, then others alphabetically."""
    present = scene.categories()
    ordered = [c for c in PREFERRED_TARGETS if c in present] + sorted(
        c for c in present if c not in PREFERRED_TARGETS
    )
    return ordered[:count]


def map_targets(queries: Sequence[str], scene: Scene) -> dict[str, TargetMapping]:
    """Each target (a category or a phrase) with the categories it names, all of which the scene
    must hold at least one of (:mod:`sage.evaluation.targets`)."""
    from sage.common.text_encoder import shared_text_encoder

    present = scene.categories()
    vocabulary = target_vocabulary(present)
    mappings = {}
    for query in dict.fromkeys(queries):
        mapping = resolve_target(query, vocabulary, shared_text_encoder)
        if not set(mapping.categories) & set(present):
            raise ValueError(
                f"scene {scene.name} has no {' or '.join(mapping.categories)} (for {query!r}); "
                f"it has {', '.join(present)}"
            )
        mappings[query] = mapping
    return mappings


class _PoseRecorder:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.poses: list[tuple[float, float, float]] = []

    def __call__(self, msg: PoseStamped) -> None:
        x, y, _ = msg.pose.position
        with self.lock:
            self.poses.append((x, y, msg.pose.yaw))

    def latest(self) -> tuple[float, float, float] | None:
        with self.lock:
            return self.poses[-1] if self.poses else None


def run_demo(
    out_dir: Path,
    scene_seed: int = 1,
    scene_dir: Path | None = None,
    targets: Sequence[str] | None = None,
    num_queries: int = 3,
    time_limit_s: float = 300.0,
    seed: int = 0,
    time_scale: float = 1.0,
    print_fn: Any = print,
    via: str = "sim",
) -> DemoReport:
    """Run the demo; writes ``report.json``, ``trajectory.png`` and the services' logs into ``out_dir``.

    ``via="ros2"`` puts the ROS 2 robot double and the bridge where the simulator service stands; the
    judging still reads the scene's ground truth here, never anything that crossed the wire.
    """
    services = demo_services(via)
    out_dir.mkdir(parents=True, exist_ok=True)
    meshes: dict[str, MeshData] = {}
    if scene_dir is None:
        scene = generate_scene(scene_seed)
        scene_dir = out_dir / "scene"
        save_scene(scene, scene_dir)
    else:
        scene, meshes = load_scene_dir(scene_dir)
    queries = list(targets) if targets else pick_targets(scene, num_queries)
    mappings = map_targets(queries, scene)
    print_fn(
        f"scene {scene.name}: {scene.kind}, {len(scene.rooms)} rooms, {scene.area_m2:.0f} m2, "
        f"{len(scene.objects)} objects; searching for {', '.join(queries)}"
    )
    for mapping in mappings.values():
        print_fn(f"  target {mapping.describe()}")
    router = f"tcp/127.0.0.1:{free_tcp_port()}"
    simulator = services[0]
    env = {
        env_prefix(simulator) + "SCENE_DIR": str(scene_dir),
        env_prefix(simulator) + "SEED": str(seed),
        **time_scale_env(time_scale, simulator),
        **(ROS2_BRIDGE_ENV if via == "ros2" else {}),
    }
    group = start_stack(services, router, log_dir=out_dir / "logs", extra_env=env)
    session = open_session(ZenohConfig(mode="client", connect=[router]))
    report = DemoReport(scene=scene.name, via=via)
    try:
        transport = Transport(session, "robot0")
        poses = _PoseRecorder()
        transport.subscribe("state/pose", PoseStamped, poses)
        client = SearchClient(transport)
        _wait_for_services(transport, group, services, timeout_s=120.0, print_fn=print_fn)
        ground_truth = SimCore(scene, SimConfig(), seed, meshes or None)
        for prompt in queries:
            line = _LiveLine(print_fn)
            started = time.monotonic()
            result = client.run(
                SearchRequest(prompt=prompt, time_limit_s=time_limit_s),
                on_status=line.update,
                start_timeout_s=120.0,
                abort=lambda: _check_alive(group),
            )
            line.close()
            verdict = judge_search(result, mappings[prompt], ground_truth)
            wall_s = time.monotonic() - started
            print_fn(
                f"{_verdict_line(verdict)}; {wall_s:.0f} s wall, {result.elapsed_s / max(wall_s, 1e-9):.1f}x real "
                "time (the sim clock waits for perception that falls behind)"
            )
            _save_views(
                transport, out_dir / "views" / f"{len(report.queries) + 1}-{prompt.replace(' ', '_')}"
            )
            report.queries.append(
                {
                    "prompt": prompt,
                    "task_id": result.task_id,
                    "target_mapping": mappings[prompt].to_json(),
                    "judgement": verdict.to_json(),
                }
            )
        trajectory = [(x, y) for x, y, _ in poses.poses]
        save_top_down(scene, out_dir / "trajectory.png", trajectory, meshes or None)
        (out_dir / "report.json").write_text(json.dumps(report.to_json(), indent=2))
        summary = report.to_json()
        print_fn(
            f"success {summary['success_rate']:.2f} (thesis definition {summary['success_rate_thesis']:.2f}), "
            f"SPL {summary['spl']:.2f}; report {out_dir / 'report.json'}, picture {out_dir / 'trajectory.png'}"
        )
        print_fn(
            "(simulator sensor models: results about the method in the simulator, not about BLIP-2 or YOLO-E)"
        )
        transport.close()
    finally:
        session.close()
        group.stop()
    return report


def _wait_for_services(
    transport: Transport, group: Any, services: Sequence[str], timeout_s: float, print_fn: Any
) -> None:
    tracker = transport.presence()
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            up = {p.service for p in tracker.alive()}
            if all(s in up for s in services):
                print_fn(f"all services up: {', '.join(services)}")
                return
            failed = group.failed()
            if failed:
                raise RuntimeError(f"{failed[0][0]} exited with code {failed[0][1]}; see its log")
            time.sleep(0.25)
        raise RuntimeError(f"services not up after {timeout_s:.0f} s: {sorted(set(services) - up)}")
    finally:
        tracker.close()


def _save_views(transport: Transport, folder: Path) -> None:
    """The coordinator's maps at the end of a query, as PNGs (best effort: a view is not a result)."""
    try:
        reply = transport.call("search/view", Empty(), ImageSet, timeout_s=30.0)
    except RpcError as exc:
        log.warning("no views for %s: %s", folder.name, exc)
        return
    folder.mkdir(parents=True, exist_ok=True)
    for name, image in reply.images.items():
        (folder / f"{name}.{image.encoding}").write_bytes(image.data)


def _check_alive(group: Any) -> None:
    failed = group.failed()
    if failed:
        name, code = failed[0]
        raise RuntimeError(f"{name} exited with code {code} during the search; see its log")


class _LiveLine:
    """A progress line rewritten in place on a terminal (one line per update elsewhere: every 10 s)."""

    def __init__(self, print_fn: Any) -> None:
        import sys

        self._tty = sys.stdout.isatty() and print_fn is print
        self._print = print_fn
        self._last = -math.inf

    def update(self, status: SearchStatus) -> None:
        if self._tty:
            print("\r" + progress_line(status)[:150].ljust(150), end="", flush=True)
        elif status.elapsed_s - self._last >= 10.0:
            self._last = status.elapsed_s
            self._print("  " + progress_line(status))

    def close(self) -> None:
        if self._tty:
            print()


def _verdict_line(j: QueryJudgement) -> str:
    mark = "SUCCESS" if j.success else "FAIL"
    extra = "" if j.success else f" ({j.failure_mode})"
    return (
        f"{j.prompt!r}: {j.outcome}, {mark}{extra}; thesis success {j.success_thesis}; SPL {j.spl:.2f} "
        f"(path {j.path_length_m:.1f} m, shortest {j.shortest_path_m:.1f} m, {j.distance_to_target_m:.2f} m from "
        f"the nearest {j.category}, {j.sim_time_s:.0f} s)"
    )

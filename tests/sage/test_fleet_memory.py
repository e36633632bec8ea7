"""Two robots share one memory over real Zenoh processes: what robot0 saw, robot1 finds from memory alone.

One router with the fleet's access control (every process logs in as its own identity: the memory and
the simulator as themselves, robot1's services as ``scorer@robot1`` and so on, the test as the
operator), one memory serving ``robot0`` and ``robot1`` (``fleet.robots``), and one simulator driving
both robots through one generated home: robot0 stands where it sees the target, robot1 starts several
metres away with the target out of view, with its own scorer, detector and coordinator. Before robot1
has seen anything of the target, its query on ``sage/robot1/memory/query`` returns a node of the target
built from robot0's keyframes only; then robot1's search, whose first memory query gives the same
node, reaches the target and declares it found. These are the simulator's sensor models: the test
checks the fleet wiring, not perception quality.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pytest

from sage.access_control import fleet_identities, robot_identity, write_credentials
from sage.common.config import ZenohConfig, env_prefix
from sage.common.errors import RpcError
from sage.common.scene import Scene, save_scene
from sage.common.schemas import MemoryQuery, MemoryReply, SearchRequest
from sage.common.transport import Transport, free_tcp_port, open_session
from sage.evaluation.judge import distance_to_footprint, judge_search
from sage.launcher import (
    FLEET_IDENTITIES_SHARED,
    ProcessGroup,
    fleet_env,
    run_args,
    service_env,
    start_router,
)
from sage.scenes.generator import generate_scene
from sage.search_client import SearchClient
from sage.services.sim.config import SimConfig
from sage.services.sim.core import SimCore

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]

SCENE_SEED = 1
SUCCESS_RADIUS_M = 1.0
"""How near the memory node must be to the target's footprint, in robot1's map frame (the evaluation's
success distance)."""
ROBOTS = ["robot0", "robot1"]
ROBOT1_SERVICES = ("scorer", "detector", "coordinator")


def _roomy_cells(sim: SimCore) -> list[tuple[float, float]]:
    """Centres of navigable cells with room for the base and the planner's padding."""
    gt, nav = sim.ground_truth, sim.config.navigation
    roomy = gt.navigable & (
        gt.clearance_m >= sim.config.base.radius_m + nav.lethal_padding_m + gt.grid.resolution_m
    )
    return [gt.grid.cell_center(int(iy), int(ix)) for iy, ix in zip(*np.nonzero(roomy), strict=True)]


def _footprint_distance(sim: SimCore, category: str, xy: tuple[float, float]) -> float:
    """Planar distance from ``xy`` to the footprint of the one ``category`` object (ground truth)."""
    (target,) = sim.ground_truth.instances_of(category)
    return distance_to_footprint(xy, target.footprint_xy)


def _plan(scene: Scene) -> tuple[str, tuple[float, float, float], tuple[float, float, float]]:
    """A target seen well from robot0's start and not at all from robot1's, which is 4 to 7 m away."""
    sim = SimCore(scene, SimConfig(), seed=0)
    cells = _roomy_cells(sim)
    rng = np.random.default_rng(0)
    counts: dict[str, int] = {}
    for obj in scene.objects:
        counts[obj.category] = counts.get(obj.category, 0) + 1
    for obj in sorted(scene.objects, key=lambda o: o.id):
        if counts[obj.category] != 1:  # one instance: the memory's best node is that object
            continue
        ox, oy = obj.pose.x_m, obj.pose.y_m
        near = [c for c in cells if 1.2 <= math.dist(c, (ox, oy)) <= 2.5]
        far = [c for c in cells if 4.0 <= math.dist(c, (ox, oy)) <= 7.0]
        if not near or not far:
            continue
        views = []
        for k in rng.permutation(len(near))[:25]:
            x, y = near[k]
            pose = (x, y, math.atan2(oy - y, ox - x))
            views.append((sim.visible_pixels([obj.id], pose)[obj.id], pose))
        pixels, start0 = max(views)
        if pixels < 3000:
            continue
        for k in rng.permutation(len(far))[:25]:
            x, y = far[k]
            start1 = (x, y, math.atan2(y - oy, x - ox))  # facing away from the target
            if sim.visible_pixels([obj.id], start1)[obj.id] == 0:
                return obj.category, start0, start1
    raise AssertionError(f"scene {SCENE_SEED} has no target with a clear view and a far start")


def _memory_node(transport: Transport, prompt: str, group: ProcessGroup, timeout_s: float) -> MemoryReply:
    """robot1's memory answer for ``prompt`` once its best node holds robot0's frames.

    robot1's own frames reach the memory too (of other objects: robot1 faces away from the target), and
    on a loaded machine they can be integrated before robot0's view of the target; until then the best
    node is whatever robot1 saw. Waiting for robot0's contribution keeps the test about what it checks:
    that robot0's object then answers robot1's query, in robot1's frame."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        assert not group.failed(), f"a process exited: {group.failed()}"
        try:
            reply = transport.call(
                "memory/query", MemoryQuery(prompt=prompt, top_k=5), MemoryReply, timeout_s=5.0
            )
        except RpcError:
            reply = None
        if reply is not None and reply.nodes and "robot0" in reply.nodes[0].origins:
            return reply
        time.sleep(1.0)
    raise AssertionError(f"the shared memory had no node of robot0's for {prompt!r} after {timeout_s:.0f} s")


def test_an_object_seen_by_robot0_is_found_by_robot1s_first_query(tmp_path: Path) -> None:
    scene = generate_scene(SCENE_SEED)
    save_scene(scene, tmp_path / "scene")
    category, start0, start1 = _plan(scene)
    router = f"tcp/127.0.0.1:{free_tcp_port()}"
    logs = tmp_path / "logs"
    credentials = write_credentials(tmp_path / "secrets", fleet_identities(ROBOTS, FLEET_IDENTITIES_SHARED))
    sim_env = fleet_env("sim", router, ROBOTS, credentials.env("sim", env_prefix("sim")))
    sim_env[env_prefix("sim") + "SCENE_DIR"] = str(tmp_path / "scene")
    sim_env[env_prefix("sim") + "FLEET__START_POSES"] = json.dumps({"robot0": start0, "robot1": start1})
    memory_env = fleet_env("memory", router, ROBOTS, credentials.env("memory", env_prefix("memory")))
    group = start_router(router, "robot0", logs, credentials, ROBOTS)
    try:
        group.start("memory", run_args("memory", None), memory_env, logs)
        group.start("sim", run_args("sim", None), sim_env, logs)
        for name in ROBOT1_SERVICES:
            own = credentials.env(robot_identity(name, "robot1"), env_prefix(name))
            group.start(
                f"{name}-robot1", run_args(name, None), service_env(router, "robot1", name, own), logs
            )
        operator = credentials.password_file("operator")
        session = open_session(
            ZenohConfig(mode="client", connect=[router], user="operator", password_file=str(operator))
        )
        try:
            robot1 = Transport(session, "robot1")
            reply = _memory_node(robot1, category, group, timeout_s=180.0)
            best = reply.nodes[0]
            distance = _footprint_distance(SimCore(scene, SimConfig(), seed=0), category, best.position[:2])
            assert distance <= SUCCESS_RADIUS_M, (category, best.position, distance)
            assert best.origins == ["robot0"], best.origins  # robot1's own frames had none of it

            result = SearchClient(robot1).run(
                SearchRequest(prompt=category, time_limit_s=120.0),
                start_timeout_s=120.0,
                abort=lambda: _assert_alive(group),
            )
            verdict = judge_search(result, category, SimCore(scene, SimConfig(), seed=0))
            assert verdict.success, (result.outcome, result.reason, verdict.to_json())
            robot1.close()
        finally:
            session.close()
    finally:
        group.stop()


def _assert_alive(group: ProcessGroup) -> None:
    assert not group.failed(), f"a process of the fleet exited: {group.failed()}"

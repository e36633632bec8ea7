"""The stack's ACL follows the manifests, and Zenoh 1.10 accepts the router config it goes into."""

from __future__ import annotations

import json
import stat
import time
from pathlib import Path

import zenoh

from sage.access_control import (
    IDENTITIES,
    access_control,
    fleet_identities,
    owned_actions,
    router_config,
    write_credentials,
)
from sage.common.config import ZenohConfig
from sage.common.manifest import load_manifest
from sage.common.transport import free_tcp_port, zenoh_config


def _denied_to(acl: dict, message: str, key: str) -> set[str]:
    rules = {r["id"] for r in acl["rules"] if message in r["messages"] and key in r["key_exprs"]}
    subjects = {s["id"]: set(s["usernames"]) for s in acl["subjects"]}
    return {u for p in acl["policies"] if rules & set(p["rules"]) for s in p["subjects"] for u in subjects[s]}


def test_only_the_owner_may_do_what_it_owns() -> None:
    acl = access_control()
    everyone = set(IDENTITIES)
    assert _denied_to(acl, "query", "sage/*/nav/**") == everyone - {"coordinator"}
    assert _denied_to(acl, "put", "sage/*/task/prompt") == everyone - {"coordinator"}
    for fleet_key in ("sage/*/fleet/claim", "sage/*/fleet/found"):  # coordinated search (docs/concepts.md)
        assert _denied_to(acl, "put", fleet_key) == everyone - {"coordinator"}
    assert _denied_to(acl, "liveliness_token", "sage/*/alive/memory/**") == everyone - {"memory"}
    for call in ("clear", "save", "load"):
        assert _denied_to(acl, "query", f"sage/*/memory/{call}") == everyone - {"operator"}
    assert _denied_to(acl, "query", "sage/*/memory/query") == set()  # anyone may ask the memory
    for port in load_manifest("sage.services.detector").outputs:
        key = "sage/*/" + port.suffix
        assert _denied_to(acl, "put", key) == everyone - {"detector"}, key
    assert all(owners for owners in owned_actions().values())


def test_a_ros2_robot_gets_the_sims_rights_and_only_the_bridge_sends_nav2_goals() -> None:
    acl = access_control()
    everyone = set(IDENTITIES)
    assert _denied_to(acl, "put", "sage/*/sensors/rgbd") == everyone - {"sim", "ros2-bridge"}
    assert _denied_to(acl, "declare_queryable", "sage/*/nav/goto") == everyone - {"sim", "ros2-bridge"}
    assert _denied_to(acl, "query", "sage/*/search/start") == everyone - {"operator", "ros2-bridge"}
    assert _denied_to(acl, "query", "**/_action/**") == everyone - {"ros2-bridge"}
    assert _denied_to(acl, "liveliness_token", "sage/*/alive/robot-double/**") == everyone - {"robot-double"}
    robot_owns = [key for key, owners in owned_actions().items() if "robot" in owners]
    assert robot_owns == [], "the robot's own link owns nothing of SAGE's"


def test_zenoh_accepts_the_router_config_and_the_secrets_are_private(tmp_path: Path) -> None:
    credentials = write_credentials(tmp_path / "secrets")
    first = credentials.password_file("memory").read_text()
    assert write_credentials(tmp_path / "secrets").password_file("memory").read_text() == first
    for path in (credentials.dictionary, credentials.password_file("operator")):
        assert stat.S_IMODE(path.stat().st_mode) == 0o600
    for folder in (credentials.folder, credentials.router_folder, credentials.password_file("sim").parent):
        assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    # one folder per identity: a container mounts its own only (docker-compose.yml's subpath mounts)
    assert sorted(p.name for p in credentials.folder.iterdir()) == sorted([*IDENTITIES, "router"])
    assert len(credentials.dictionary.read_text().splitlines()) == len(IDENTITIES)
    path = router_config([f"tcp/127.0.0.1:{free_tcp_port()}"], credentials)
    config = zenoh.Config.from_file(str(path))
    assert json.loads(config.get_json("access_control/enabled")) is True
    zenoh.open(config).close()


def test_a_containers_router_config_names_the_dictionary_where_it_is_mounted(tmp_path: Path) -> None:
    credentials = write_credentials(tmp_path / "secrets")
    path = router_config(["tcp/0.0.0.0:7447"], credentials, Path("/etc/sage/secrets"))
    assert path == credentials.router_folder / "router.json5"
    dictionary = json.loads(path.read_text())["transport"]["auth"]["usrpwd"]["dictionary_file"]
    assert dictionary == "/etc/sage/secrets/users.txt"


def test_a_fleets_acl_gives_each_robots_services_their_own_robots_keys_only() -> None:
    robots = ("robot0", "robot1")
    acl = access_control(robots=robots, shared=("memory", "operator", "sim"))
    identities = set(fleet_identities(robots, ("memory", "operator", "sim")))
    assert {"memory", "operator", "sim", "coordinator@robot0", "scorer@robot1"} <= identities
    assert "coordinator" not in identities and "sim@robot0" not in identities
    assert _denied_to(acl, "put", "sage/robot0/fleet/claim") == identities - {"coordinator@robot0"}
    coordinators = {"coordinator@robot0", "coordinator@robot1"}
    assert _denied_to(acl, "put", "sage/*/fleet/claim") == identities - coordinators  # robots not named
    assert _denied_to(acl, "query", "sage/robot1/nav/**") == identities - {"coordinator@robot1"}
    # the one simulated world publishes every robot's sensors; a robot's ROS 2 bridge only its own
    assert _denied_to(acl, "put", "sage/robot0/sensors/rgbd") == identities - {"sim", "ros2-bridge@robot0"}
    assert _denied_to(acl, "query", "sage/*/memory/clear") == identities - {"operator"}
    assert access_control() == access_control(robots=())  # one robot's stack is unchanged


def test_zenoh_holds_each_robots_coordinator_to_its_own_claims(tmp_path: Path) -> None:
    """A real router with the fleet ACL: robot1's coordinator cannot claim goals as robot0."""
    robots = ("robot0", "robot1")
    credentials = write_credentials(tmp_path / "secrets", fleet_identities(robots))
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = zenoh.open(zenoh.Config.from_file(str(router_config([endpoint], credentials, robots=robots))))

    def login(identity: str) -> zenoh.Session:
        settings = ZenohConfig(
            mode="client",
            connect=[endpoint],
            user=identity,
            password_file=str(credentials.password_file(identity)),
        )
        return zenoh.open(zenoh_config(settings))

    received: list[str] = []
    sessions = [login("operator"), login("coordinator@robot1"), login("sim@robot0")]
    operator, coordinator1, sim0 = sessions
    try:
        operator.declare_subscriber("sage/**", lambda sample: received.append(str(sample.key_expr)))
        time.sleep(0.5)
        for key in ("sage/robot0/fleet/claim", "sage/robot1/fleet/claim", "sage/robot9/fleet/claim"):
            coordinator1.put(key, b"claim")
        sim0.put("sage/robot0/state/pose", b"pose")
        sim0.put("sage/robot1/state/pose", b"pose")
        deadline = time.monotonic() + 5.0
        while len(received) < 3 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)
    finally:
        for s in sessions:
            s.close()
        router.close()
    assert sorted(received) == [
        "sage/robot0/state/pose",
        "sage/robot1/fleet/claim",
        "sage/robot9/fleet/claim",
    ]

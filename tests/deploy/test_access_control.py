"""The stack router's access control across two network namespaces (sage.access_control).

The router and the owners of the guarded actions (stand-ins logged in as the sim, the memory and the
coordinator) run in the "robot" namespace; from the other namespace, a peer without credentials, a peer
holding the scorer's identity and one holding the operator's try every guarded action. The first cannot
connect; the scorer's identity is refused exactly the guarded actions (its own output still arrives);
the operator may administer the memory and cancel searches but not drive the robot or forge a prompt.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from deploy_support import PYTHON, REPO, ROBOT_ADDRESS, Host, Processes, wait_until

from sage.access_control import router_config, write_credentials

pytestmark = pytest.mark.slow

PEER = str(REPO / "tests/deploy/acl_peer.py")
GUARDED = ("nav/goto", "memory/clear", "memory/save", "memory/load", "search/cancel")


def attempt(host: Host, router: str, *args: str) -> dict:
    result = host.exec([PYTHON, PEER, "attempt", "--connect", router, *args], timeout_s=60)
    return dict(json.loads(result.stdout.strip().splitlines()[-1]))


def test_guarded_actions_are_refused_to_strangers_and_to_other_identities(
    two_hosts: tuple[Host, Host], processes: Processes, tmp_path: Path
) -> None:
    robot, outside = two_hosts
    router = f"tcp/{ROBOT_ADDRESS}:7447"
    credentials = write_credentials(tmp_path / "secrets")
    config = router_config([router], credentials)
    env = dict(
        os.environ,
        SAGE_ROUTER__ZENOH__CONFIG_FILE=str(config),
        SAGE_ROUTER__ZENOH__LISTEN=json.dumps([router]),
        SAGE_ROUTER__METRICS_HOST="127.0.0.1",
    )
    processes.start("router", [PYTHON, "-m", "sage", "router"], env, netns=robot.netns)
    until, report = tmp_path / "until", tmp_path / "report.json"
    owners = processes.start(
        "owners",
        [
            PYTHON,
            PEER,
            "owners",
            "--connect",
            router,
            "--credentials",
            str(credentials.folder),
            "--report",
            str(report),
            "--until",
            str(until),
        ],
        netns=robot.netns,
    )
    wait_until(lambda: "ready" in owners.log.read_text(), 60, "the owners to connect", processes.logs)

    stranger = attempt(outside, router)
    operator = attempt(outside, router, "--user", "operator", "--credentials", str(credentials.folder))
    scorer = processes.start(
        "scorer-identity",
        [
            PYTHON,
            PEER,
            "attempt",
            "--connect",
            router,
            "--user",
            "scorer",
            "--credentials",
            str(credentials.folder),
            "--linger-s",
            "8",
        ],
        netns=outside.netns,
    )
    line = wait_until(lambda: scorer.log.read_text().strip(), 60, "the scorer-identity peer's attempts")
    until.touch()
    wait_until(report.exists, 30, "the owners' report", processes.logs)
    seen = json.loads(report.read_text())
    as_scorer = json.loads(line.splitlines()[-1])

    assert stranger["connected"] is False  # no credentials: the link itself is refused
    assert as_scorer["connected"] is True and as_scorer["answered"] == dict.fromkeys(GUARDED, 0)
    assert operator["answered"] == {**dict.fromkeys(GUARDED, 1), "nav/goto": 0}
    assert seen["similarity"] == ["from scorer"]  # the scorer's own output gets through
    assert seen["prompts"] == []  # neither identity may publish task/prompt
    assert [t for t in seen["tokens"] if "forged" in t] == [] and any(
        "alive/memory/real" in t for t in seen["tokens"]
    )
    assert seen["memory_query_replies"] == ["done"]  # the forged memory/query queryable was refused
    assert seen["own_nav_call_served"] is True  # the coordinator itself may drive the robot
    assert seen["served"] == {
        "nav/goto": 1,
        "memory/clear": 1,
        "memory/save": 1,
        "memory/load": 1,
        "memory/query": 1,
        "search/cancel": 1,
    }

"""Zenoh access control for the stack's routers, derived from the service manifests.

Who may do what follows from who owns it: the service whose manifest lists an output is the only one
that may publish it (a fake ``task/prompt`` once changed the scorer's prompt), the service that serves
a queryable the only one that may declare it, ``alive/<service>/**`` tokens and the health queryable
belong to that service (nine fake detector tokens once cut the real detector's rate through the replica
partition), only the coordinator may call ``nav/**`` (the robot's motion), and only the ``operator``
identity (people and their tools) may call ``memory/{clear,save,load}`` and ``search/{start,cancel}``
(the ROS 2 bridge may start searches too: ROS users request them through it). Only the bridge may call
ROS 2 actions (Nav2's goals) through the router; the ``robot`` identity is a ROS 2 robot's own Zenoh
link, which may carry the robot's topics (ROS keys are not SAGE's to guard) but nothing SAGE owns.

Zenoh's ACL (1.x: ``access_control`` with ``rules``, ``subjects`` and ``policies``) matches subjects by
the user name a link authenticated with, so every link to a router with this ACL authenticates
(``transport/auth/usrpwd``, one user and password per identity: :func:`write_credentials`); a peer
without credentials cannot connect at all. The ACL denies each owned action to every identity but its
owner and allows the rest, including reading: it guards control of the robot and the memory, not
confidentiality (the links that leave the machine are TLS, deploy/remote-memory/).
"""

from __future__ import annotations

import json
import os
import secrets
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sage.common.manifest import KEY_PREFIX, load_manifest

STACK_SERVICES = ("sim", "scorer", "detector", "memory", "coordinator")
ROBOT_BRIDGE = "ros2-bridge"
"""A ROS 2 robot in the simulator's place: it owns what its manifest lists, the sim's outputs and nav/*."""
SERVICE_MANIFESTS: dict[str, str] = {
    **{service: f"sage.services.{service}" for service in STACK_SERVICES},
    ROBOT_BRIDGE: "sage.services.ros2_bridge",
    "robot-double": "sage.ros2",
}
"""Each service identity and the package whose manifest says what it owns."""
ROBOT = "robot"
"""A ROS 2 robot's own Zenoh link (rmw_zenoh's router or zenoh-bridge-ros2dds): it owns nothing of SAGE's."""
OPERATOR = "operator"
IDENTITIES = (*SERVICE_MANIFESTS, ROBOT, OPERATOR)
OPERATOR_CALLS = ("memory/clear", "memory/save", "memory/load", "search/start", "search/cancel")
COORDINATOR_CALLS = ("nav/**",)
BRIDGE_CALLS = ("search/start",)
"""The bridge starts searches that ROS users request on its search topic (docs/robot.md)."""
ROS_ACTIONS = "**/_action/**"
"""Every ROS 2 action's services under both key conventions (``<domain>/<action>/_action/send_goal/...``
under rmw_zenoh, ``<action>/_action/send_goal`` under zenoh-bridge-ros2dds): Nav2's goals move the
robot, so through SAGE's router only the bridge may call them, as only the coordinator may call nav/**."""


FLEET_SHARED = ("memory", OPERATOR)
"""Identities a fleet has once, whatever its size: the one memory every robot shares, and the people."""


def robot_identity(identity: str, robot: str) -> str:
    """The identity of ``robot``'s own instance of a per-robot service in a fleet: ``coordinator@robot1``."""
    return f"{identity}@{robot}"


def fleet_identities(robots: Sequence[str], shared: Iterable[str] = FLEET_SHARED) -> tuple[str, ...]:
    """Every identity of a fleet: ``shared`` ones once, every other one once per robot."""
    once = tuple(i for i in IDENTITIES if i in set(shared))
    return (*once, *(robot_identity(i, r) for r in robots for i in IDENTITIES if i not in once))


def _key(suffix: str, robot: str = "*") -> str:
    return f"sage/{robot}/{suffix}"


def owned_actions(
    robots: Sequence[str] = (), shared: Iterable[str] = FLEET_SHARED
) -> dict[tuple[str, str], set[str]]:
    """``(Zenoh message, key expression)`` to the identities that alone may send it.

    Without ``robots``: one robot's stack, every identity once. With ``robots`` (a fleet on one router),
    an identity not in ``shared`` is one per robot (:func:`robot_identity`), and each instance owns its
    actions under its own robot's keys only: robot1's coordinator may claim goals as robot1 and drive
    robot1, never robot0. The ``sage/*`` rule stays beside the per-robot ones, owned by all instances, so
    a robot the ACL does not name is guarded too. ``shared`` identities own their actions for every robot.
    """
    shared = set(shared)
    owners: dict[tuple[str, str], set[str]] = defaultdict(set)

    def own(message: str, suffix: str, identity: str) -> None:
        owners[message, _key(suffix)].update(
            [identity] if not robots or identity in shared else [robot_identity(identity, r) for r in robots]
        )
        for robot in robots:
            owners[message, _key(suffix, robot)].add(
                identity if identity in shared else robot_identity(identity, robot)
            )

    for service, package in SERVICE_MANIFESTS.items():
        manifest = load_manifest(package)
        for port in manifest.outputs:
            suffix = port.key.removeprefix(KEY_PREFIX)
            own("put", suffix, service)
            own("declare_queryable", suffix, service)  # latched outputs answer late joiners' gets
        for rpc in manifest.queryables:
            own("declare_queryable", rpc.key.removeprefix(KEY_PREFIX), service)
        own("liveliness_token", f"alive/{service}/**", service)
        own("declare_queryable", f"health/{service}/**", service)
    for call in COORDINATOR_CALLS:
        own("query", call, "coordinator")
    for call in OPERATOR_CALLS:
        own("query", call, OPERATOR)
    for call in BRIDGE_CALLS:
        own("query", call, ROBOT_BRIDGE)
    bridges = [robot_identity(ROBOT_BRIDGE, r) for r in robots] if ROBOT_BRIDGE not in shared else []
    owners["query", ROS_ACTIONS].update(bridges or [ROBOT_BRIDGE])
    # a robot's rule that grants what the sage/* rule grants adds nothing
    return {
        (message, key): owning
        for (message, key), owning in owners.items()
        if not key.startswith("sage/")
        or key.split("/", 2)[1] == "*"
        or owning != owners[message, "sage/*/" + key.split("/", 2)[2]]
    }


def access_control(
    usernames: Mapping[str, str] | None = None,
    robots: Sequence[str] = (),
    shared: Iterable[str] = FLEET_SHARED,
) -> dict[str, Any]:
    """The ``access_control`` section of a router's config.

    ``usernames`` maps each identity that may connect to its Zenoh user name (default: every identity,
    named as itself: :data:`IDENTITIES`, or a fleet's :func:`fleet_identities` when ``robots`` are
    given); an action is denied to every listed identity but its owners (:func:`owned_actions`).
    """
    shared = tuple(shared)
    identities = fleet_identities(robots, shared) if robots else IDENTITIES
    users = dict(usernames) if usernames is not None else {i: i for i in identities}
    grouped: dict[tuple[frozenset[str], str], list[str]] = defaultdict(list)
    for (message, key), owning in sorted(owned_actions(robots, shared).items()):
        grouped[frozenset(owning), message].append(key)
    rules, subjects, policies = [], {}, []
    for (owners, message), keys in sorted(grouped.items(), key=lambda g: (sorted(g[0][0]), g[0][1])):
        others = sorted(users[i] for i in users if i not in owners)
        if not others:
            continue
        owner_id = "+".join(sorted(owners))
        rule_id = f"only {owner_id}: {message}"
        rules.append(
            {
                "id": rule_id,
                "permission": "deny",
                "flows": ["ingress"],
                "messages": [message],
                "key_exprs": keys,
            }
        )
        subject_id = f"all but {owner_id}"
        subjects[subject_id] = {"id": subject_id, "usernames": others}
        policies.append({"rules": [rule_id], "subjects": [subject_id]})
    return {
        "enabled": True,
        "default_permission": "allow",
        "rules": rules,
        "subjects": list(subjects.values()),
        "policies": policies,
    }


@dataclass(frozen=True)
class Credentials:
    """Where one stack's credentials lie: a folder per identity and one for the router.

    ``IDENTITY/password`` is that identity's alone and ``router/`` holds the router's dictionary and
    config, so a container can mount just its own folder (docker-compose.yml mounts the secrets volume
    with a ``subpath`` per service): a compromised detector cannot read the operator's password.
    """

    folder: Path

    @property
    def router_folder(self) -> Path:
        return self.folder / "router"

    @property
    def dictionary(self) -> Path:
        return self.router_folder / "users.txt"

    def password_file(self, identity: str) -> Path:
        return self.folder / identity / "password"

    def env(self, identity: str, prefix: str) -> dict[str, str]:
        """The ``SAGE_<PREFIX>__ZENOH__{USER,PASSWORD_FILE}`` variables of ``identity``."""
        return {
            f"{prefix}ZENOH__USER": identity,
            f"{prefix}ZENOH__PASSWORD_FILE": str(self.password_file(identity)),
        }


def write_credentials(folder: Path, identities: Iterable[str] = IDENTITIES) -> Credentials:
    """A random password per identity (``IDENTITY/password``) and the router's ``router/users.txt``.

    Files are mode 600 and folders 700. Passwords already in ``folder`` are kept, so services
    restarted later still log in.
    """
    credentials = Credentials(folder)
    _private_folder(folder)
    lines = []
    for identity in identities:
        path = credentials.password_file(identity)
        _private_folder(path.parent)
        if not path.is_file():
            _write_private(path, secrets.token_hex(24) + "\n")
        lines.append(f"{identity}:{path.read_text().strip()}\n")
    _private_folder(credentials.router_folder)
    _write_private(credentials.dictionary, "".join(lines))
    return credentials


def router_config(
    listen: list[str],
    credentials: Credentials,
    seen_at: Path | None = None,
    robots: Sequence[str] = (),
    shared: Iterable[str] = FLEET_SHARED,
) -> Path:
    """Write the router's Zenoh config with the dictionary and the ACL to ``router/router.json5``.

    ``seen_at``: where the router process finds the router folder, if not where it is written (the
    compose router mounts it at /etc/sage/secrets). ``robots``, ``shared``: a fleet's ACL
    (:func:`owned_actions`). The file is JSON, which is valid JSON5.
    """
    folder = credentials.router_folder if seen_at is None else seen_at
    config = {
        "mode": "router",
        "listen": {"endpoints": listen},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"auth": {"usrpwd": {"dictionary_file": str(folder / credentials.dictionary.name)}}},
        "access_control": access_control(robots=robots, shared=shared),
    }
    path = credentials.router_folder / "router.json5"
    _write_private(path, json.dumps(config, indent=2) + "\n")
    return path


LINK_PLACEHOLDERS = ("@LINK_USER@", "@LINK_PASSWORD@")
GATEWAY_IDENTITY = "memory"


def gateway_config(template: Path, credentials: Credentials) -> Path:
    """Write the remote-memory gateway's config with the credentials of its link to the stack's router.

    The gateway (deploy/remote-memory/) is a second router that relays the memory host's traffic; the
    stack's router authenticates it like any other link, as the memory: everything it relays is held to
    what the memory owns twice, by the gateway's own ACL and by the stack's. Zenoh reads an outgoing
    link's password only inline, so the rendered file (``gateway/zenoh-gateway.json5``, mode 600) holds
    it, filled in from ``template`` (make-certs.sh's output, with ``@LINK_USER@`` and ``@LINK_PASSWORD@``).
    """
    text = template.read_text()
    missing = [p for p in LINK_PLACEHOLDERS if p not in text]
    if missing:
        raise ValueError(
            f"{template} has no {' or '.join(missing)}: it was rendered by an older make-certs.sh; "
            "run deploy/remote-memory/make-certs.sh -f again"
        )
    password = credentials.password_file(GATEWAY_IDENTITY).read_text().strip()
    text = text.replace("@LINK_USER@", GATEWAY_IDENTITY).replace("@LINK_PASSWORD@", password)
    path = credentials.folder / "gateway" / "zenoh-gateway.json5"
    _private_folder(path.parent)
    _write_private(path, text)
    return path


def _private_folder(path: Path) -> None:
    path.mkdir(parents=True, exist_ok=True)
    path.chmod(0o700)


def _write_private(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with open(fd, "w") as file:
        file.write(text)

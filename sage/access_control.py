"""Zenoh access control for the stack's routers, derived from the service manifests.

Who may do what follows from who owns it: the service whose manifest lists an output is the only one
that may publish it (a fake ``task/prompt`` once changed the scorer's prompt), the service that serves
a queryable the only one that may declare it, ``alive/<service>/**`` tokens and the health queryable
belong to that service (nine fake detector tokens once cut the real detector's rate through the replica
partition), only the coordinator may call ``nav/**`` (the robot's motion), and only the ``operator``
identity (people and their tools) may call ``memory/{clear,save,load}`` and ``search/{start,cancel}``.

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
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sage.common.manifest import KEY_PREFIX, load_manifest

STACK_SERVICES = ("sim", "scorer", "detector", "memory", "coordinator")
OPERATOR = "operator"
IDENTITIES = (*STACK_SERVICES, OPERATOR)
OPERATOR_CALLS = ("memory/clear", "memory/save", "memory/load", "search/start", "search/cancel")
COORDINATOR_CALLS = ("nav/**",)


def _key(suffix: str) -> str:
    return f"sage/*/{suffix}"


def owned_actions() -> dict[tuple[str, str], set[str]]:
    """``(Zenoh message, key expression)`` to the identities that alone may send it."""
    owners: dict[tuple[str, str], set[str]] = defaultdict(set)
    for service in STACK_SERVICES:
        manifest = load_manifest(f"sage.services.{service}")
        for port in manifest.outputs:
            key = _key(port.key.removeprefix(KEY_PREFIX))
            owners["put", key].add(service)
            owners["declare_queryable", key].add(service)  # latched outputs answer late joiners' gets
        for rpc in manifest.queryables:
            owners["declare_queryable", _key(rpc.key.removeprefix(KEY_PREFIX))].add(service)
        owners["liveliness_token", _key(f"alive/{service}/**")].add(service)
        owners["declare_queryable", _key(f"health/{service}/**")].add(service)
    for call in COORDINATOR_CALLS:
        owners["query", _key(call)].add("coordinator")
    for call in OPERATOR_CALLS:
        owners["query", _key(call)].add(OPERATOR)
    return owners


def access_control(usernames: Mapping[str, str] | None = None) -> dict[str, Any]:
    """The ``access_control`` section of a router's config.

    ``usernames`` maps each identity that may connect to its Zenoh user name (default: every identity,
    named as itself); an action is denied to every listed identity but its owners.
    """
    users = dict(usernames) if usernames is not None else {i: i for i in IDENTITIES}
    grouped: dict[tuple[frozenset[str], str], list[str]] = defaultdict(list)
    for (message, key), owning in sorted(owned_actions().items()):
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
    """Where one stack's credentials lie: the router's dictionary and one password file per identity."""

    folder: Path

    @property
    def dictionary(self) -> Path:
        return self.folder / "users.txt"

    def password_file(self, identity: str) -> Path:
        return self.folder / f"{identity}.password"

    def env(self, identity: str, prefix: str) -> dict[str, str]:
        """The ``SAGE_<PREFIX>__ZENOH__{USER,PASSWORD_FILE}`` variables of ``identity``."""
        return {
            f"{prefix}ZENOH__USER": identity,
            f"{prefix}ZENOH__PASSWORD_FILE": str(self.password_file(identity)),
        }


def write_credentials(folder: Path, identities: Iterable[str] = IDENTITIES) -> Credentials:
    """A random password per identity (``IDENTITY.password``) and the router's ``users.txt``, mode 600.

    Passwords already in ``folder`` are kept, so services restarted later still log in.
    """
    folder.mkdir(parents=True, exist_ok=True)
    folder.chmod(0o700)
    credentials = Credentials(folder)
    lines = []
    for identity in identities:
        path = credentials.password_file(identity)
        if not path.is_file():
            _write_private(path, secrets.token_hex(24) + "\n")
        lines.append(f"{identity}:{path.read_text().strip()}\n")
    _write_private(credentials.dictionary, "".join(lines))
    return credentials


def router_config(listen: list[str], credentials: Credentials, path: Path) -> Path:
    """Write a router's Zenoh config with the dictionary and the ACL to ``path`` (JSON, valid JSON5)."""
    config = {
        "mode": "router",
        "listen": {"endpoints": listen},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"auth": {"usrpwd": {"dictionary_file": str(credentials.dictionary)}}},
        "access_control": access_control(),
    }
    _write_private(path, json.dumps(config, indent=2) + "\n")
    return path


def _write_private(path: Path, text: str) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with open(fd, "w") as file:
        file.write(text)

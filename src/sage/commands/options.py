"""Flags that several commands share: the Zenoh session and a service's config sources."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sage.common.config import ZenohConfig

LOCAL_ROUTER = "tcp/127.0.0.1:7447"
"""The router `sage up` starts and the other commands connect to by default."""

CONNECT_VARIABLE = "SAGE_CONNECT"
"""Endpoints (comma-separated) the client commands connect to when no --connect is given: how the
compose stack's `sage` container (`docker compose run --rm sage search bed`) finds its router."""

ROBOT_VARIABLE = "SAGE_ROBOT"
"""The robot id of the client commands when no --robot is given."""

USER_VARIABLE = "SAGE_ZENOH_USER"
PASSWORD_FILE_VARIABLE = "SAGE_ZENOH_PASSWORD_FILE"
"""The Zenoh user and password file of the client commands, for a router with access control
(`sage up --access-control` prints them): the operator identity of sage.access_control."""


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Every option's default after its help (unless unset or already said); a text with line breaks of
    its own (the top description, the exit-code table) kept as written, any other wrapped."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if "\n" in text.strip():
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if action.default is None or action.default is False or action.default == argparse.SUPPRESS:
            return text
        if "default" in text:
            return text
        return super()._get_help_string(action)


class ArgumentParser(argparse.ArgumentParser):
    """The parser of every ``sage`` command and sub-command: all share :class:`HelpFormatter`.

    Sub-parsers are made of the parent's class, so setting it once on the top parser covers the
    commands that modules add below.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)


class DeprecatedAlias(argparse.Action):
    """An old option name that still works for one release: stores into the new option and warns."""

    def __init__(self, option_strings: Sequence[str], dest: str, replacement: str, **kwargs: Any) -> None:
        self.replacement = replacement
        kwargs.setdefault("help", f"deprecated alias of {replacement}")
        super().__init__(option_strings, dest, **kwargs)

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: str | Sequence[Any] | None,
        option_string: str | None = None,
    ) -> None:
        warn_deprecated(str(option_string), self.replacement)
        setattr(namespace, self.dest, values)


def warn_deprecated(old: str, new: str) -> None:
    """The one warning every deprecated name prints, on stderr (stdout may be a script's JSON)."""
    print(f"sage: warning: {old} is deprecated and goes in the next release; use {new}", file=sys.stderr)


def add_zenoh_arguments(parser: argparse.ArgumentParser, service: bool = False) -> None:
    """The same Zenoh flags on every command that opens a session (as in Zenoh's own examples).

    ``service``: the flags override a service's config (its ``zenoh`` section), so that is their default;
    otherwise the command is a client of the local router.
    """
    defaults = (
        ("the service's config",) * 3
        if service
        else ("client", f"${CONNECT_VARIABLE}, else {LOCAL_ROUTER} (the router of `sage up`)", "nothing")
    )
    group = parser.add_argument_group("zenoh")
    group.add_argument(
        "--mode", choices=["peer", "client", "router"], help=f"Zenoh session mode (default: {defaults[0]})"
    )
    group.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help=f"endpoint to connect to, repeatable (default: {defaults[1]})",
    )
    group.add_argument(
        "--listen",
        action="append",
        metavar="ENDPOINT",
        help=f"endpoint to listen on, repeatable (default: {defaults[2]})",
    )
    group.add_argument(
        "--robot",
        default=None,
        help="robot id in key expressions (default: "
        + ("the service's config" if service else f"${ROBOT_VARIABLE}, else robot0")
        + ")",
    )


def add_service_config_arguments(parser: argparse.ArgumentParser, set_help: str | None = None) -> None:
    """``--config FILE`` and repeatable ``--set KEY=VALUE`` for a service's config."""
    parser.add_argument("--config", help="YAML config file (default: the built-in defaults)")
    parser.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help=set_help or "override a config field, repeatable",
    )


def client_session(args: argparse.Namespace) -> ZenohConfig:
    """The session of a command that talks to a running stack: a client of the local router by default."""
    from sage.common.config import ZenohConfig

    from_environment = [e.strip() for e in os.environ.get(CONNECT_VARIABLE, "").split(",") if e.strip()]
    return ZenohConfig(
        mode=args.mode or "client",
        connect=args.connect or from_environment or [LOCAL_ROUTER],
        listen=args.listen or [],
        user=os.environ.get(USER_VARIABLE) or None,
        password_file=os.environ.get(PASSWORD_FILE_VARIABLE) or None,
    )


def robot_id(args: argparse.Namespace) -> str:
    """The robot named with ``--robot``, else ``$SAGE_ROBOT``, else robot0."""
    return str(args.robot or os.environ.get(ROBOT_VARIABLE) or "robot0")


def service_config(args: argparse.Namespace) -> tuple[Any, Any]:
    """The service class named by ``args.service`` and its effective config (defaults, file, flags, env)."""
    from sage.common.config import load_config
    from sage.registry import service_class

    cls = service_class(args.service)
    return cls, load_config(cls.config_model, args.service, args.config, _overrides(args))


def _overrides(args: argparse.Namespace) -> list[str]:
    """``--set`` items, then the Zenoh flags as the config fields they stand for."""
    out = list(args.set or [])
    if args.mode:
        out.append(f"zenoh.mode={args.mode}")
    if args.connect:
        out.append(f"zenoh.connect={json.dumps(args.connect)}")
    if args.listen:
        out.append(f"zenoh.listen={json.dumps(args.listen)}")
    if args.robot:
        out.append(f"robot_id={args.robot}")
    return out

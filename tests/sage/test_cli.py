"""The ``sage`` command line: every command mounted from its own module, flags and defaults as documented."""

from __future__ import annotations

import importlib

import pytest

from sage.cli import COMMANDS, build_parser, main
from sage.commands.bench import format_result


def parse(*argv: str) -> dict:
    args = vars(build_parser().parse_args(list(argv)))
    args.pop("func")
    return args


def test_every_command_module_has_the_shape_the_dispatcher_mounts() -> None:
    for command in COMMANDS.values():
        for module_path in command.modules:
            module = importlib.import_module(module_path)
            assert hasattr(module, "add_commands") or (
                hasattr(module, "add_arguments") and hasattr(module, "run")
            )


def test_defaults_of_the_stack_commands() -> None:
    assert parse("up") == {
        "verbose": False,
        "command": "up",
        "services": ["sim", "scorer", "detector", "memory", "coordinator"],
        "router": "tcp/127.0.0.1:7447",
        "robot": None,
        "config_dir": None,
        "log_dir": None,
        "duration_s": None,
    }
    demo = parse("demo")
    assert (demo["scene_seed"], demo["queries"], demo["time_limit_s"], demo["seed"], demo["time_scale"]) == (
        1,
        3,
        300.0,
        0,
        2.0,
    )
    search = parse("search", "bed", "a red chair")
    assert search["prompts"] == ["bed", "a red chair"]
    assert (search["time_limit_s"], search["soft_threshold"], search["hard_threshold"]) == (300.0, 0.6, 0.8)
    assert parse("view")["out"] == "views"
    assert parse("ping")["timeout_s"] == 2.0


def test_service_commands_take_config_sources_and_zenoh_flags() -> None:
    args = parse("run", "memory", "--set", "a=1", "--set", "b=2", "--connect", "tcp/x:1", "--mode", "client")
    assert (args["service"], args["set"], args["connect"], args["mode"]) == (
        "memory",
        ["a=1", "b=2"],
        ["tcp/x:1"],
        "client",
    )
    assert parse("config", "show", "scorer")["config_command"] == "show"


def test_a_benchmark_adds_its_own_arguments_when_asked_for() -> None:
    args = parse("bench", "sim", "--frames", "3", "--json")
    assert (args["bench"], args["frames"], args["json"], args["threads"]) == ("sim", 3, True, 1)
    with pytest.raises(SystemExit):
        parse("bench", "transport", "--frames-per-second", "3")


def test_format_result_nests_and_rounds() -> None:
    assert format_result({"a": {"b": 1.234567}, "c": "x"}) == "a:\n  b: 1.235\nc: x"


def test_config_show_prints_the_effective_config_and_bad_overrides_fail_cleanly(capsys) -> None:
    assert main(["config", "show", "scorer", "--set", "rate_hz=5"]) == 0
    assert "rate_hz: 5.0" in capsys.readouterr().out
    assert main(["config", "show", "scorer", "--set", "no_such_field=1"]) == 2
    assert "no_such_field" in capsys.readouterr().err

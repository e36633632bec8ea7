"""The ``sage`` command line: every command mounted from its own module, flags and defaults as documented."""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Iterator

import pytest

from sage.cli import COMMANDS, build_parser, main
from sage.commands.bench import format_result
from sage.commands.failures import describe, one_line
from sage.commands.options import HelpFormatter
from sage.commands.search import exit_code
from sage.common.config import ConfigError
from sage.common.errors import ErrorCode, RpcError, SageError
from sage.common.exit_codes import ExitCode
from sage.registry import BENCHMARKS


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
    assert (
        parse("up").items()
        >= {
            "verbose": False,
            "command": "up",
            "services": ["sim", "scorer", "detector", "memory", "coordinator"],
            "router": "tcp/127.0.0.1:7447",
            "robot": None,
            "config_dir": None,
            "log_dir": None,
            "duration_s": None,
            "run_dir": "runs/up",
            "no_snapshots": False,
            "access_control": False,
        }.items()
    )
    demo = parse("demo")
    assert (
        demo["scene_seed"],
        demo["queries"],
        demo["time_limit_s"],
        demo["episode_seed"],
        demo["time_scale"],
    ) == (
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


def every_parser(parser: argparse.ArgumentParser | None = None) -> Iterator[argparse.ArgumentParser]:
    """The top parser and every command and sub-command below it (benchmarks with their own flags)."""
    parser = parser or build_parser()
    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                if parser.prog == "sage bench":
                    importlib.import_module(BENCHMARKS[name][0]).add_arguments(sub)
                yield from every_parser(sub)


def test_every_option_says_its_default_and_every_duration_its_unit() -> None:
    parsers = list(every_parser())
    assert len(parsers) > 20
    for parser in parsers:
        formatter = parser.formatter_class
        assert isinstance(formatter, type), parser.prog
        assert issubclass(formatter, argparse.ArgumentDefaultsHelpFormatter), parser.prog
        help_text = " ".join(parser.format_help().split())
        for action in parser._actions:
            if not action.option_strings or action.help == argparse.SUPPRESS:
                continue
            text = " ".join(HelpFormatter(parser.prog)._get_help_string(action).split())  # type: ignore[union-attr]
            name = f"{parser.prog} {action.option_strings[-1]}"
            assert text, f"{name} has no help"
            if action.default not in (None, False) and action.default != argparse.SUPPRESS:
                assert "default" in text, f"{name} does not say its default {action.default!r}"
            if action.option_strings[-1].endswith("-s") and action.type is float:
                assert any(unit in text for unit in ("second", "(s)", "sim-time")), (
                    f"{name}: seconds of what?"
                )
        assert "exit codes" in help_text or parser.prog != "sage"


def test_help_shows_the_exit_codes(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for code in ExitCode:
        assert f"\n  {int(code)}  " in out, code


def test_deprecated_names_still_work_and_warn(capsys: pytest.CaptureFixture[str]) -> None:
    old = parse("search", "bed", "--zero-shot", "a door to a bedroom")
    assert old["value_map_prompt"] == "a door to a bedroom"
    assert "--zero-shot is deprecated" in capsys.readouterr().err
    assert parse("demo", "--seed", "7")["episode_seed"] == 7
    assert "use --episode-seed" in capsys.readouterr().err
    assert parse("demo", "--episode-seed", "7")["episode_seed"] == 7
    assert capsys.readouterr().err == ""


def test_run_does_not_list_the_router_and_the_router_has_its_own_command(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    usage = capsys.readouterr().out
    choices = usage[usage.index("{sim,") :].split("}")[0]
    assert choices.startswith("{sim,scorer,detector,memory,coordinator") and "router" not in choices
    assert parse("run", "router")["service"] == "router"  # deprecated, warns when it runs
    assert parse("router", "--listen", "tcp/127.0.0.1:7447")["service"] == "router"


@pytest.mark.parametrize(
    ("error", "code"),
    [
        (ConfigError("invalid scorer config: x: Extra inputs are not permitted"), ExitCode.USAGE),
        (ValueError("bad value"), ExitCode.USAGE),
        (KeyError("unknown service 'x'"), ExitCode.USAGE),
        (SageError(ErrorCode.UNAVAILABLE, "cannot open a Zenoh session"), ExitCode.UNREACHABLE),
        (
            SageError(ErrorCode.BAD_REQUEST, "zenoh.user is set but zenoh.password_file is not"),
            ExitCode.USAGE,
        ),
        (RpcError(ErrorCode.UNAVAILABLE, "no reply from sage/robot0/search/start"), ExitCode.UNREACHABLE),
        (RpcError(ErrorCode.NOT_READY, "no pose or map yet"), ExitCode.UNREACHABLE),
        (RpcError(ErrorCode.TIMEOUT, "did not answer"), ExitCode.UNREACHABLE),
        (RpcError(ErrorCode.NOT_FOUND, "no running search 'x'"), ExitCode.REFUSED),
        (RpcError(ErrorCode.BAD_REQUEST, "prompt too long"), ExitCode.REFUSED),
        (RpcError(ErrorCode.FAILED, "RuntimeError: boom"), ExitCode.REFUSED),
    ],
)
def test_each_failure_has_its_exit_code_and_one_line(error: Exception, code: ExitCode) -> None:
    failure = describe(error)
    assert failure is not None and failure.code == code
    assert "\n" not in failure.message and failure.message


def test_an_error_that_names_its_exit_code_keeps_it() -> None:
    class WeightsMissing(FileNotFoundError):
        exit_code = ExitCode.MISSING_MODEL

    failure = describe(WeightsMissing("no /models/yoloe-11s-seg.pt"))
    assert failure is not None and failure.code == ExitCode.MISSING_MODEL
    assert describe(RuntimeError("unexpected")) is None


def test_zenoh_errors_lose_their_rust_source_location() -> None:
    raw = (
        "Unable to connect to any of [Single(tcp/127.0.0.1:1)]!  at "
        "/root/.cargo/git/checkouts/zenoh-9c599d5ef3e0480e/cc83980/zenoh/src/net/runtime/orchestrator.rs:447."
    )
    assert (
        one_line(SageError(ErrorCode.UNAVAILABLE, raw))
        == "Unable to connect to any of [Single(tcp/127.0.0.1:1)]!"
    )


def test_unexpected_errors_are_one_line_and_minus_v_shows_the_traceback(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def boom(args: argparse.Namespace) -> int:
        raise RuntimeError("something broke\nacross lines")

    monkeypatch.setattr("sage.commands.config.show_config", boom)
    assert main(["config", "show", "scorer"]) == ExitCode.NOT_FOUND
    (line,) = capsys.readouterr().err.splitlines()
    assert line == "sage: error: RuntimeError: something broke across lines (-v shows the traceback)"
    assert main(["-v", "config", "show", "scorer"]) == ExitCode.NOT_FOUND
    assert "Traceback" in capsys.readouterr().err


def test_search_exits_0_only_when_every_target_was_found() -> None:
    assert exit_code(["found", "found"]) == ExitCode.OK
    assert exit_code(["found", "found_by_other"]) == ExitCode.OK  # a fleet robot found it
    for outcomes in (["found", "not_found"], ["timeout"], ["canceled"]):
        assert exit_code(outcomes) == ExitCode.NOT_FOUND

"""``sage eval`` mounted the way the top-level CLI mounts command modules."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from sage.evaluation.cli import add_commands, make_run_default

ORACLE = """
name: cli-oracle
split: test
num_scenes: 1
starts_per_scene: 1
queries_per_episode: 2
time_limit_s: 60
workers: 1
arms:
  - name: oracle
    policy: oracle
"""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sage")
    sub = parser.add_subparsers(dest="command", required=True)
    ev = sub.add_parser("eval")
    actions = ev.add_subparsers(dest="eval_command", required=True, metavar="ACTION")
    add_commands(actions)
    make_run_default(ev, actions)
    return parser


def test_list_names_the_configs(capsys: pytest.CaptureFixture[str]) -> None:
    args = _parser().parse_args(["eval", "list", "--json"])
    assert args.func(args) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["e2"]["split"] == "dev" and len(rows["e2"]["arms"]) == 6
    assert rows["smoke"]["episodes_per_arm"] == 2 and rows["smoke"]["queries_per_episode"] == 2


def test_run_is_the_default(tmp_path: Path) -> None:
    args = _parser().parse_args(["eval", "--config", "e4", "--workers", "3"])
    assert args.func.__name__ == "cmd_run" and args.config == "e4" and args.workers == 3
    args = _parser().parse_args(["eval", "report", str(tmp_path)])
    assert args.func.__name__ == "cmd_report"


@pytest.mark.slow
def test_run_json_and_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "oracle.yaml"
    config.write_text(ORACLE)
    out = tmp_path / "run"
    args = _parser().parse_args(
        ["eval", "--config", str(config), "--out", str(out), "--json", "--no-progress", "--report"]
    )
    assert args.func(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["session"]["queries_written"] == 2
    for key in (
        "episodes_per_hour",
        "five_query_episodes_per_hour",
        "sim_s_per_wall_s",
        "worker_cpu_s_per_query",
    ):
        assert summary["session"][key] > 0
    assert summary["arms"]["oracle"]["queries"] == 2
    assert (out / "report.md").read_text().startswith("# Evaluation report: cli-oracle")
    args = _parser().parse_args(["eval", "report", str(out), "--json"])
    assert args.func(args) == 0
    assert "oracle" in json.loads(capsys.readouterr().out)["arms"]

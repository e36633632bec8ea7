"""Whole runs: same seed same numbers, resume after an interruption gives the same totals, the worker
pool gives what one process gives, and the report is written from the files."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

import pytest

from sage.common.config import ConfigError
from sage.evaluation.config import EvalConfig, load_eval_config
from sage.evaluation.episode import TIMING_FIELDS
from sage.evaluation.harness import run_evaluation, start_method
from sage.evaluation.metrics import group_by_arm, summarize_arm
from sage.evaluation.report import write_report
from sage.evaluation.results import RESULTS_FILE, ResultStore, read_run_json

pytestmark = pytest.mark.slow

TINY = """
name: tiny
split: dev
num_scenes: 1
starts_per_scene: 1
queries_per_episode: 2
time_limit_s: 20
workers: 1
example_trajectories: 1
stack:
  sim.raycast_threads: 1
arms:
  - name: sage
  - name: oracle
    policy: oracle
"""

ORACLE_ONLY = """
name: oracles
split: test
num_scenes: 2
starts_per_scene: 1
queries_per_episode: 3
time_limit_s: 60
workers: 2
arms:
  - name: oracle
    policy: oracle
"""


def _config(tmp_path: Path, text: str, *overrides: str) -> EvalConfig:
    path = tmp_path / "config.yaml"
    path.write_text(text)
    return load_eval_config(str(path), list(overrides))


def _numbers(run_dir: Path) -> list[dict[str, Any]]:
    """The records without wall-clock fields, in a fixed order."""
    records = [{k: v for k, v in r.items() if k not in TIMING_FIELDS} for r in ResultStore(run_dir).load()]
    return sorted(records, key=lambda r: (r["arm"], r["scene_seed"], r["start_index"], r["query_index"]))


@pytest.fixture(scope="module")
def first_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, EvalConfig]:
    root = tmp_path_factory.mktemp("run")
    config = _config(root, TINY)
    session = run_evaluation(config, root / "a", progress=False)
    assert session.queries_written == 4 and session.episodes_run == 2 and not session.failed_episodes
    return root / "a", config


def test_records_hold_what_the_metrics_need(first_run: tuple[Path, EvalConfig]) -> None:
    run_dir, _ = first_run
    records = ResultStore(run_dir).load()
    assert {r["arm"] for r in records} == {"sage", "oracle"}
    sage = [r for r in records if r["arm"] == "sage"]
    assert [r["category"] for r in sage] == [r["category"] for r in records if r["arm"] == "oracle"]
    for r in sage:
        assert r["stages"]["sim.render_rgbd"]["calls"] > 0
        assert r["memory"]["blocks_used"] > 0
        assert all(set(t) == {"track", "truth", "target", "observations"} for t in r["tracks"])
        assert set(r["commit_rule"]) == {"soft_threshold", "hard_threshold", "sustained_s", "max_gap_s"}
        assert r["trajectory"][0] == [round(r["start_pose"][0], 3), round(r["start_pose"][1], 3)]
    oracle = [r for r in records if r["arm"] == "oracle"]
    assert any(r["success"] for r in oracle)
    assert all(r["spl"] > 0.8 if r["success"] else r["outcome"] == "timeout" for r in oracle)  # 20 s is short
    info = read_run_json(run_dir)
    assert info is not None
    assert info["seeds"]["query_seed"] == 42 and info["seeds"]["scene_seeds"] == [1000]
    assert info["sessions"][0]["code_version"]
    assert "instance" not in json.dumps(info["arms"]["sage"]["stack"]["scorer"])


def test_same_seed_same_numbers(first_run: tuple[Path, EvalConfig], tmp_path: Path) -> None:
    run_dir, config = first_run
    run_evaluation(config, tmp_path / "b", progress=False)
    assert _numbers(tmp_path / "b") == _numbers(run_dir)


def test_resume_after_interruption_gives_the_same_totals(
    first_run: tuple[Path, EvalConfig], tmp_path: Path
) -> None:
    """Keep the first SAGE query and half of the next line, as a run killed mid-write leaves them."""
    run_dir, config = first_run
    lines = (run_dir / RESULTS_FILE).read_text().splitlines(keepends=True)
    resumed = tmp_path / "c"
    resumed.mkdir()
    shutil.copy(run_dir / "run.json", resumed / "run.json")
    (resumed / RESULTS_FILE).write_text(lines[0] + lines[1][: len(lines[1]) // 2])
    session = run_evaluation(config, resumed, progress=False)
    assert (
        session.queries_written == 3
    )  # SAGE query 2 (after re-running query 1 unwritten) and the oracle's two
    assert _numbers(resumed) == _numbers(run_dir)
    totals = {a: summarize_arm(a, rs) for a, rs in group_by_arm(ResultStore(resumed).load()).items()}
    assert totals == {a: summarize_arm(a, rs) for a, rs in group_by_arm(ResultStore(run_dir).load()).items()}
    info = read_run_json(resumed)
    assert info is not None and len(info["sessions"]) == 2
    again = run_evaluation(config, resumed, progress=False)
    assert again.queries_written == 0 and again.episodes_planned == 0


def test_a_different_config_does_not_resume(first_run: tuple[Path, EvalConfig], tmp_path: Path) -> None:
    run_dir, _ = first_run
    other = _config(tmp_path, TINY, "time_limit_s=21")
    with pytest.raises(ConfigError, match="different config"):
        run_evaluation(other, run_dir, progress=False)


def test_resuming_with_other_code_warns(
    first_run: tuple[Path, EvalConfig], tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    run_dir, config = first_run
    resumed = tmp_path / "d"
    shutil.copytree(run_dir, resumed)
    info = json.loads((resumed / "run.json").read_text())
    info["sessions"][0]["code_version"] = "git 0000000"
    (resumed / "run.json").write_text(json.dumps(info))
    with caplog.at_level("WARNING", logger="sage.evaluation.harness"):
        assert run_evaluation(config, resumed, progress=False).queries_written == 0
    assert "mix code versions" in caplog.text and "git 0000000" in caplog.text


def test_report_from_the_files(first_run: tuple[Path, EvalConfig], tmp_path: Path) -> None:
    run_dir, _ = first_run
    path, summary = write_report(run_dir, tmp_path / "report")
    text = path.read_text()
    for heading in (
        "Success rate and SPL",
        "Paired comparison",
        "Failure modes",
        "confusion matrices",
        "Loop rates",
        "simulator's sensor models",
    ):
        assert heading in text
    for figure in (
        "sr_spl.png",
        "spl_by_position.png",
        "failure_modes.png",
        "pr_curves.png",
        "confusion.png",
    ):
        assert (tmp_path / "report" / figure).stat().st_size > 5_000
    assert set(summary["arms"]) == {"sage", "oracle"} and summary["reference_arm"] == "sage"
    oracle = summary["arms"]["oracle"]
    assert oracle["sr_ci"]["low"] <= oracle["sr"] <= oracle["sr_ci"]["high"]
    paired = oracle["paired_to_reference"]
    assert paired["reference"] == "sage" and paired["queries"] == 2
    assert paired["sr_difference"]["value"] == pytest.approx(oracle["sr"] - summary["arms"]["sage"]["sr"])
    assert "sage" in summary["detection"]["confusion"] and "oracle" not in summary["detection"]["confusion"]


def test_worker_pool_matches_one_process(tmp_path: Path) -> None:
    config = _config(tmp_path, ORACLE_ONLY)
    pooled = run_evaluation(config, tmp_path / "pool", progress=False)
    assert pooled.workers == 2 and pooled.queries_written == 6
    assert pooled.start_method == start_method()  # spawn once this test process has imported Zenoh
    one = run_evaluation(config, tmp_path / "one", workers=1, progress=False)
    assert one.start_method is None
    assert _numbers(tmp_path / "pool") == _numbers(tmp_path / "one")


def test_forked_workers_from_the_command_line_match_one_process(tmp_path: Path) -> None:
    # `sage eval` in a fresh process forks its workers; their SAGE queries equal those run in this one
    path = tmp_path / "config.yaml"
    raster = "  sim.raycast_threads: 1\n  sim.renderer: raster\n"
    path.write_text(TINY.replace("workers: 1", "workers: 2").replace("  sim.raycast_threads: 1\n", raster))
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "sage",
            "eval",
            "--config",
            str(path),
            "--out",
            str(tmp_path / "cli"),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    sessions = read_run_json(tmp_path / "cli")["sessions"]  # type: ignore[index]
    assert sessions[-1]["start_method"] == "fork" and sessions[-1]["queries_written"] == 4
    run_evaluation(load_eval_config(str(path)), tmp_path / "one", workers=1, progress=False)
    assert _numbers(tmp_path / "cli") == _numbers(tmp_path / "one")


def test_workers_fork_only_from_a_plain_process(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("torch", "zenoh", "moderngl"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.setattr(threading, "active_count", lambda: 1)  # earlier tests may have left threads
    assert start_method() == "fork"
    monkeypatch.setitem(sys.modules, "zenoh", sys)  # any module object: only its presence counts
    assert start_method() == "spawn"
    monkeypatch.delitem(sys.modules, "zenoh")
    monkeypatch.setattr(threading, "active_count", lambda: 2)
    assert start_method() == "spawn"
    monkeypatch.setattr(threading, "active_count", lambda: 1)
    monkeypatch.setattr(sys, "platform", "darwin")
    assert start_method() == "spawn"


def test_partial_run_then_the_rest(tmp_path: Path) -> None:
    config = _config(tmp_path, ORACLE_ONLY, "workers=1")
    first = run_evaluation(config, tmp_path / "p", progress=False, max_episodes=1)
    assert first.episodes_run == 1
    rest = run_evaluation(config, tmp_path / "p", progress=False)
    assert rest.episodes_run == 1 and len(ResultStore(tmp_path / "p").load()) == 6

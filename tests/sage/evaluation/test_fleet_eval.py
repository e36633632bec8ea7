"""Fleet arms in the evaluation (E7): config rules, a real harness run of one robot against two on the
same episode, and the report's time to find, total path and speed-up against hand-worked numbers."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from sage.common.config import ConfigError
from sage.evaluation.config import EvalConfig, load_eval_config
from sage.evaluation.harness import run_evaluation
from sage.evaluation.paired import matched_queries, paired_ratio
from sage.evaluation.report import write_report
from sage.evaluation.report_fleet import fleet_section, time_to_find_s, total_path_m
from sage.evaluation.results import ResultStore

PAIR = """
name: pair
split: dev
num_scenes: 1
starts_per_scene: 1
queries_per_episode: 2
time_limit_s: 25
workers: 2
reference_arm: solo
stack:
  sim.raycast_threads: 1
  sim.renderer: raster
fleet:
  start_within_m: 4.0
arms:
  - name: solo
  - name: pair
    robots: 2
    overrides:
      coordinator.fleet.enabled: true
"""


def _config(tmp_path: Path, text: str, *overrides: str) -> EvalConfig:
    path = tmp_path / "config.yaml"
    path.write_text(text)
    return load_eval_config(str(path), list(overrides))


def test_an_arm_names_its_robots_and_the_experiment_places_them(tmp_path: Path) -> None:
    config = _config(tmp_path, PAIR)
    pair = config.arms[1]
    assert pair.robot_ids() == ["robot0", "robot1"]
    fleet = config.fleet_of(pair)
    assert fleet.robots == ["robot0", "robot1"] and fleet.start_within_m == 4.0
    assert config.fleet_of(config.arms[0]).robots == ["robot0"]


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("arms=[{name: o, policy: oracle, robots: 2}]", "the oracle drives one robot"),
        ("fleet={robots: [a, b]}", "fleet.robots and fleet.start_poses must stay empty"),
        ("home_changes={moves: 1}", "home changes are not run with a fleet yet"),
        ("arms=[{name: big, robots: 17}]", "less than or equal to 16"),
    ],
)
def test_fleet_settings_that_cannot_run_are_refused(tmp_path: Path, override: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        _config(tmp_path, PAIR, override)


def _record(
    arm: str, scene: int, query: int, success: bool, time_s: float, path: float, **fleet: Any
) -> dict:
    record = {
        "arm": arm,
        "scene_seed": scene,
        "start_index": 0,
        "query_index": query,
        "success": success,
        "spl": 0.5 if success else 0.0,
        "outcome": "found" if success else "timeout",
        "sim_time_s": time_s,
        "path_length_m": path,
        "category": "bed",
        "trajectory": [[1.0, 1.0], [2.0, 1.5]],
    }
    if fleet:
        robot = {"outcome": "found", "trajectory": [[1.0, 1.0], [1.5, 2.0]]}
        record["fleet"] = {"robots": {"robot0": robot, "robot1": robot}, "finder": "robot1", **fleet}
    return record


def test_time_to_find_counts_a_failure_as_the_time_limit_and_path_sums_the_robots() -> None:
    assert time_to_find_s(_record("a", 0, 0, True, 30.0, 5.0), 120.0) == 30.0
    assert time_to_find_s(_record("a", 0, 0, False, 80.0, 5.0), 120.0) == 120.0
    assert total_path_m(_record("a", 0, 0, True, 30.0, 5.0)) == 5.0
    assert total_path_m(_record("a", 0, 0, True, 30.0, 5.0, total_path_length_m=9.0)) == 9.0


def test_the_speed_up_is_the_reference_mean_over_the_arm_mean(tmp_path: Path) -> None:
    """Solo needs 40 s and 60 s per episode pair of queries, the pair 20 s and 30 s: twice as fast, for
    every episode alike, so the interval is the point; and the pair drives 1.5 times the path."""
    solo = [_record("solo", s, q, True, 20.0 + 20.0 * q, 4.0) for s in range(6) for q in range(2)]
    pair = [
        _record("pair", s, q, True, 10.0 + 10.0 * q, 3.0, total_path_length_m=6.0)
        for s in range(6)
        for q in range(2)
    ]
    ratio = paired_ratio(matched_queries("pair", pair, "solo", solo), lambda r: float(r["sim_time_s"]))
    assert (ratio.value, ratio.low, ratio.high) == pytest.approx((2.0, 2.0, 2.0))
    lines, out = fleet_section({"solo": solo, "pair": pair}, 120.0, tmp_path, "solo")
    entry = out["arms"]["pair"]
    assert entry["robots"] == 2 and entry["finders"] == {"robot1": 12}
    assert entry["time_to_find_difference_s"]["value"] == pytest.approx(-15.0)
    assert entry["total_path_difference_m"]["value"] == pytest.approx(2.0)
    assert entry["speed_up"]["value"] == pytest.approx(2.0)
    assert [i["value"] for i in entry["time_to_find_by_query_position"]] == pytest.approx([10.0, 20.0])
    assert out["arms"]["solo"]["finders"] == {"robot0": 12}
    assert any("| pair | 2 |" in line for line in lines) and (tmp_path / "fleet.png").is_file()
    assert any("fleet_example_0_1.png" in line for line in lines)  # the most time saved: 20 s, query 1
    assert fleet_section({"solo": solo}, 120.0, tmp_path) == ([], {})


@pytest.mark.slow
def test_one_robot_and_two_search_the_same_episode_and_the_report_pairs_them(tmp_path: Path) -> None:
    """A real run: both arms' robot0 starts at the episode's start pose; the pair's records say who
    found each target and how far each robot drove; the report gives the fleet section."""
    config = _config(tmp_path, PAIR)
    session = run_evaluation(config, tmp_path / "run", progress=False)
    assert session.queries_written == 4 and not session.failed_episodes
    records = {(r["arm"], r["query_index"]): r for r in ResultStore(tmp_path / "run").load()}
    assert records["solo", 0]["start_pose"] == records["pair", 0]["fleet"]["robots"]["robot0"]["start_pose"]
    assert "fleet" not in records["solo", 0]
    for query in range(2):
        record = records["pair", query]
        fleet = record["fleet"]
        assert set(fleet["robots"]) == {"robot0", "robot1"}
        assert fleet["judged_robot"] == (fleet["finder"] or "robot0")
        judged = fleet["robots"][fleet["judged_robot"]]
        assert record["final_pose"] == judged["final_pose"] and record["path_length_m"] == pytest.approx(
            judged["path_length_m"]
        )
        assert fleet["total_path_length_m"] == pytest.approx(
            sum(r["path_length_m"] for r in fleet["robots"].values())
        )
        if fleet["finder"] is not None:
            others = [r for name, r in fleet["robots"].items() if name != fleet["finder"]]
            assert all(r["outcome"] == "found_by_other" for r in others)
            assert fleet["time_to_find_s"] == pytest.approx(record["sim_time_s"])
    _, summary = write_report(tmp_path / "run", tmp_path / "report")
    assert set(summary["fleet"]["arms"]) == {"solo", "pair"}
    assert "speed_up" in summary["fleet"]["arms"]["pair"]
    assert "## Fleet: time to find and total path" in (tmp_path / "report" / "report.md").read_text()

"""End to end: SAGE finds the targets in seeded homes, in the synchronous runner and over real Zenoh processes.

These are results of the simulator's sensor models; they check that the whole method works together,
not how well BLIP-2 or YOLO-E would do.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sage.demo import pick_targets, run_demo
from sage.evaluation.judge import judge_run
from sage.runner import SyncRunner
from sage.scenes.generator import generate_scene
from sage.stack import StackConfig, build_cores

pytestmark = pytest.mark.slow

SCENE_SEEDS = (1, 2, 3)


@pytest.mark.timeout(900)
@pytest.mark.parametrize("scene_seed", SCENE_SEEDS)
def test_sync_runner_finds_targets(scene_seed: int) -> None:
    """At least one of three targets per home. The sim detector misses and confuses objects as the
    thesis's YOLO-E does (docs/perception.md, calibration: recall 0.64 at τ 0.8 per query, wrong-object
    stops), so one home may give a single success (seed 3: a bed never confirmed and a wrong-object
    stop); the success rate itself is E1's to measure, not this test's."""
    scene = generate_scene(scene_seed)
    cores = build_cores(StackConfig(), scene, seed=0)
    runner = SyncRunner(cores)
    verdicts = []
    for category in pick_targets(scene, 3):
        run = runner.run_query(category, time_limit_s=180.0)
        verdicts.append(judge_run(run, category, cores.sim))
    found = [v for v in verdicts if v.success]
    assert len(found) >= 1, [v.to_json() for v in verdicts]
    assert all(0.0 < v.spl <= 1.0 for v in found)


def test_same_seed_same_numbers() -> None:
    results = []
    for _ in range(2):
        scene = generate_scene(1)
        cores = build_cores(StackConfig(), scene, seed=0)
        run = SyncRunner(cores).run_query(pick_targets(scene, 1)[0], time_limit_s=60.0)
        results.append((run.status.outcome, run.path_length_m, run.final_pose, run.sim_time_s))
    assert results[0] == results[1]


@pytest.mark.timeout(1200)
def test_demo_over_zenoh_processes(tmp_path: Path) -> None:
    report = run_demo(
        tmp_path, scene_seed=1, num_queries=3, time_limit_s=300.0, time_scale=2.0, print_fn=lambda *_: None
    )
    data = json.loads((tmp_path / "report.json").read_text())
    assert (tmp_path / "trajectory.png").stat().st_size > 10_000
    assert len(data["queries"]) == 3
    successes = sum(q["judgement"]["success"] for q in report.queries)
    assert successes >= 2, data

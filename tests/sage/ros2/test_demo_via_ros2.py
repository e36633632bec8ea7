"""`sage demo --via ros2` in its one-query form: the robot double and the bridge in the simulator's place,
every sensor message and Nav2 goal in ROS 2 wire formats, judged against the scene's ground truth.

The three-query demo takes several minutes on two cores (docs/robot.md gives the figures); CI runs one.
These are results of the simulator's sensor models. The run is live (every service paces itself on the wall
clock), so the robot's route differs from run to run: the bed was found after 28 to 185 s of simulated time in
the runs measured, and one CI run timed out at 300 s after a long detour. The time limit therefore leaves room
for such a detour; the test is about the ROS 2 path working end to end, not about how quickly the search ends.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sage.demo import run_demo

pytestmark = pytest.mark.slow


@pytest.mark.timeout(900)
def test_the_demo_finds_the_bed_through_the_robot_double_and_the_bridge(tmp_path: Path) -> None:
    report = run_demo(
        tmp_path,
        scene_seed=1,
        num_queries=1,
        time_limit_s=600.0,
        time_scale=2.0,
        via="ros2",
        print_fn=lambda *_: None,
    )
    data = json.loads((tmp_path / "report.json").read_text())
    assert data["via"] == "ros2" and [q["prompt"] for q in data["queries"]] == ["bed"]
    judgement = report.queries[0]["judgement"]
    assert judgement["success"], {
        key: judgement.get(key) for key in ("outcome", "reason", "sim_time_s", "path_length_m")
    }
    assert {p.name for p in (tmp_path / "logs").iterdir()} >= {"robot-double.log", "ros2-bridge.log"}

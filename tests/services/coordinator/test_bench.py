"""The coordinator benchmark runs end to end on a small map (figures are not checked: speed is the bench's job)."""

from __future__ import annotations

import argparse

from sage.bench import coordinator


def test_bench_runs_on_a_small_map():
    parser = argparse.ArgumentParser()
    coordinator.add_arguments(parser)
    result = coordinator.run(parser.parse_args(["--size-m", "10", "--steps", "30", "--warmup", "2"]))
    assert result["map_cells"] == 200 * 200
    assert result["cycle"]["n"] == 30
    assert set(result["stages_median"]) == {
        "value_map_update_ms",
        "exploration_cast_one_pose_ms",
        "frontiers_refresh_one_view_ms",
        "frontiers_refresh_whole_explored_box_ms",
        "scoring_and_fusion_ms",
    }

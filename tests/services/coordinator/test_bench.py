"""The coordinator benchmark runs end to end on a small map (figures are not checked: speed is the bench's job)."""

from __future__ import annotations

import argparse

from sage.bench import coordinator


def test_bench_runs_on_a_small_map():
    parser = argparse.ArgumentParser()
    coordinator.add_arguments(parser)
    args = ["--size-m", "10", "--steps", "30", "--warmup", "2", "--occupancy-steps", "10"]
    result = coordinator.run(parser.parse_args(args))
    assert result["map_cells"] == 200 * 200
    assert result["cycle"]["n"] == 30
    assert result["cycle_with_occupancy"]["n"] == 10
    # one cast per pose: the exploration and relevance maps reuse the value map's
    assert result["visibility"]["reuses"] >= result["visibility"]["casts"]
    assert set(result["stages_median"]) == {
        "value_map_update_ms",
        "shared_cast_one_pose_ms",
        "separate_casts_one_pose_ms",
        "frontiers_refresh_one_view_ms",
        "frontiers_refresh_whole_explored_box_ms",
        "scoring_and_fusion_ms",
    }

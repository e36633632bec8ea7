"""``sage eval parity``'s comparison: same targets found or not, and what it prints."""

from __future__ import annotations

import json

from sage.evaluation.parity import ModeResult, ParityReport, ParityRow


def _mode(outcome: str, success: bool, path_m: float, spl: float) -> ModeResult:
    return ModeResult.of(
        {"outcome": outcome, "success": success, "path_length_m": path_m, "spl": spl, "sim_time_s": 50.0}
    )


def test_both_modes_finding_the_same_targets_is_parity_even_with_other_paths() -> None:
    rows = [
        ParityRow("bed", _mode("found", True, 43.0, 0.20), _mode("found", True, 44.9, 0.19)),
        ParityRow("sink", _mode("timeout", False, 80.0, 0.0), _mode("timeout", False, 75.0, 0.0)),
    ]
    report = ParityReport("home-1", rows, 400.0, 430.0)
    assert report.same_targets_found
    table = report.table()
    assert "bed" in table and "43.0" in table and "44.9" in table
    assert table.splitlines()[-1].startswith("the same targets found in both modes")
    data = json.loads(json.dumps(report.to_json()))
    assert data["same_targets_found"] is True
    assert data["queries"][0]["processes"]["path_length_m"] == 44.9
    assert "sensor models" in data["label"]


def test_a_target_found_in_one_mode_only_breaks_parity() -> None:
    row = ParityRow("toilet", _mode("found", True, 90.0, 0.1), _mode("timeout", False, 120.0, 0.0))
    report = ParityReport("home-1", [row], 1.0, 1.0)
    assert not report.same_targets_found
    assert "NO" in report.table().splitlines()[2]
    assert report.table().splitlines()[-1].startswith("the modes differ")

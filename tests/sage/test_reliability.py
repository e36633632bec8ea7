"""The reliability check in its bounded form: every fault kind once, on a real stack of processes.

`sage check reliability --minutes N` is the long form (docs/operations.md). Here the stack takes the
fuzz over every key and queryable, one SIGKILL during a search, one during snapshot saves, and a 15 s
soak; the report must show nothing crashed, hung or lost.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from sage.reliability.check import check_reliability

pytestmark = pytest.mark.slow


@pytest.mark.timeout(900)
def test_the_stack_survives_fuzz_kills_and_a_kill_mid_snapshot(tmp_path: Path) -> None:
    report = check_reliability(0.0, tmp_path, search_time_limit_s=20.0, kill=("detector",))
    assert report.ok, report.table()
    assert report.payloads_rejected >= report.payloads_sent > 100
    assert report.requests_refused == report.requests_sent > 100
    assert [k.service for k in report.kills] == ["detector", "memory (mid-save)"]
    assert all(k.noticed_s is not None and k.noticed_s < 5.0 for k in report.kills)
    assert report.snapshot_kill["verified"] == report.snapshot_kill["files"] > 0
    assert set(report.rss_mb) == {"sim", "scorer", "detector", "memory", "coordinator"}

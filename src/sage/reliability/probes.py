"""What a running stack says about itself: services' metrics pages and their processes' memory."""

from __future__ import annotations

import urllib.request
from collections import defaultdict
from pathlib import Path

from prometheus_client.parser import text_string_to_metric_families


def metric_samples(port: int, names: tuple[str, ...], timeout_s: float = 5.0) -> dict[tuple[str, str], float]:
    """``(sample name, key label or loop label)`` to value, summed, for the samples called ``names``."""
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=timeout_s) as response:
        text = response.read().decode()
    values: dict[tuple[str, str], float] = defaultdict(float)
    for family in text_string_to_metric_families(text):
        for sample in family.samples:
            if sample.name not in names:
                continue
            label = sample.labels.get("key") or sample.labels.get("loop") or ""
            values[sample.name, label] += sample.value
    return dict(values)


def rss_mb(pid: int) -> float:
    """Resident memory of process ``pid`` in MiB (Linux ``/proc``); 0 when it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return 0.0
    return 0.0

"""``sage perception calibrate`` on a couple of real simulated views: summary, plots and the CLI."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from sage.calibrate import CLASSES, add_commands, gather, plot, summarise

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def samples():  # type: ignore[no-untyped-def]
    return gather(scenes=1, views=4, seed=5, similar_cosine=0.55)


def test_every_visible_instance_is_classified_once_per_prompt(samples) -> None:  # type: ignore[no-untyped-def]
    assert samples.frames == 4
    n = len(samples.instance_class)
    assert (
        n
        == len(samples.instance_detected)
        == len(samples.instance_confidence)
        == len(samples.instance_distance_m)
    )
    assert set(samples.instance_class) <= set(CLASSES)
    assert all(
        c == 0.0 for c, d in zip(samples.instance_confidence, samples.instance_detected, strict=True) if not d
    )
    assert (
        len(samples.scorer_value)
        == len(samples.scorer_distance_m)
        == samples.frames * len(set(samples.scorer_prompt))
    )


def test_summary_is_json_and_plots_are_written(samples, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    summary = summarise(samples)
    json.dumps(summary)
    assert set(summary["detector"]) >= set(CLASSES)
    assert all(0.0 <= v <= 1.0 for v in samples.scorer_value)
    paths = plot(samples, tmp_path)
    assert [p.name for p in paths] == [
        "detector_confidence.png",
        "detector_rate_vs_distance.png",
        "scorer_vs_distance.png",
    ]
    assert all(p.stat().st_size > 1000 for p in paths)


def test_the_command_is_registered_with_its_options(tmp_path: Path) -> None:
    parser = argparse.ArgumentParser()
    add_commands(parser.add_subparsers(dest="action"))
    args = parser.parse_args(["calibrate", "--json", "--out", str(tmp_path), "--scenes", "2", "--views", "3"])
    assert (args.json, args.out, args.scenes, args.views) == (True, tmp_path, 2, 3)
    assert callable(args.func)

"""``sage perception calibrate``: per-query figures from search-like tours, per-view statistics, plots
and the CLI, on small configurations (the full calibration check is the command itself, see
docs/perception.md: a few tours are too few queries for the thesis tolerance)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest

from sage.calibrate import (
    CALIBRATION_SEED,
    CLASSES,
    add_commands,
    gather,
    plot,
    queries,
    scene_seeds,
    summarise,
)
from sage.calibrate.tours import drive, spin
from sage.evaluation.config import SPLITS


def test_calibration_scenes_stay_clear_of_the_evaluation_splits() -> None:
    assert not set(scene_seeds(CALIBRATION_SEED, 50)) & {s for split in SPLITS.values() for s in split}
    with pytest.raises(ValueError, match="test split"):
        scene_seeds(1990, 20)
    with pytest.raises(ValueError, match="dev split"):
        scene_seeds(1019, 1)


def test_a_spin_turns_once_and_a_drive_keeps_the_view_spacing() -> None:
    turn = spin(1.0, 2.0, 0.5, step_rad=1.5 / 3.5)
    assert len(turn) == 15 and {(x, y) for x, y, _ in turn} == {(1.0, 2.0)}
    assert turn[1][2] - turn[0][2] == pytest.approx(2 * math.pi / 15)
    path = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]])
    poses = drive(path, step_m=0.5)
    assert len(poses) == 6  # 3 m of path, a view every 0.5 m
    steps = np.hypot(*np.diff(np.array([p[:2] for p in poses]), axis=0).T)
    assert steps[0] == pytest.approx(0.5) and steps[-1] == pytest.approx(0.5)
    assert poses[0][2] == pytest.approx(0.0)  # facing along the first leg
    assert poses[-1][2] == pytest.approx(math.pi / 2)  # and along the last


def test_the_per_query_summary_compares_rates_with_the_thesis() -> None:
    outcomes = [
        queries.QueryOutcome(5000, 0, "bed", 10, True, 0.85, 0.0),
        queries.QueryOutcome(5000, 0, "tv", 10, True, 0.55, 0.9),
        queries.QueryOutcome(5000, 0, "sink", 10, False, 0.0, 0.65),
        queries.QueryOutcome(5000, 0, "oven", 10, False, 0.0, 0.0),
    ]
    per_query = queries.summarise(outcomes)["per_query"]
    assert per_query["target_observed"]["peak_rate"] == {"0.5": 1.0, "0.6": 0.5, "0.8": 0.5}
    assert per_query["target_never_seen"]["peak_rate"] == {"0.5": 0.5, "0.6": 0.5, "0.8": 0.0}
    assert per_query["target_observed"]["thesis"] == {"0.5": 0.909, "0.6": 0.892, "0.8": 0.636}
    assert per_query["target_observed"]["within_tolerance"] is False
    assert per_query["target_observed"]["queries"] == 2


@pytest.mark.slow
def test_the_command_prints_the_per_query_figures_as_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    parser = argparse.ArgumentParser()
    add_commands(parser.add_subparsers(dest="action"))
    args = parser.parse_args(
        ["calibrate", "--json", "--out", str(tmp_path), "--scenes", "1", "--tours", "1", "--views", "2"]
    )
    assert args.func(args) == 0
    summary = json.loads(capsys.readouterr().out)
    for condition in ("target_observed", "target_never_seen"):
        entry = summary["per_query"][condition]
        assert set(entry["peak_rate"]) == {"0.5", "0.6", "0.8"}
        assert all(math.isnan(v) or 0.0 <= v <= 1.0 for v in entry["peak_rate"].values())
        assert entry["thesis"] == queries.THESIS_DETECTOR_ONLY[condition]
        assert isinstance(entry["within_tolerance"], bool)
    assert summary["per_query"]["target_observed"]["queries"] >= 1
    assert summary["fusion_validation"]["computed"] is False
    assert summary["fusion_validation"]["thesis"] == queries.THESIS_FUSION
    assert summary["settings"]["scene_seeds"] == [CALIBRATION_SEED, CALIBRATION_SEED]
    assert [Path(p).name for p in summary["plots"]] == [
        "detector_per_query.png",
        "detector_confidence.png",
        "detector_rate_vs_distance.png",
        "scorer_vs_distance.png",
    ]
    assert all(Path(p).stat().st_size > 1000 for p in summary["plots"])


@pytest.fixture(scope="module")
def samples():  # type: ignore[no-untyped-def]
    return gather([CALIBRATION_SEED + 5], views=4, seed=5, similar_cosine=0.55)


@pytest.mark.slow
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


@pytest.mark.slow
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
    args = parser.parse_args(["calibrate", "--json", "--out", str(tmp_path), "--scenes", "2", "--tours", "3"])
    assert (args.json, args.out, args.scenes, args.tours, args.views) == (True, tmp_path, 2, 3, 15)
    assert args.seed == CALIBRATION_SEED
    assert callable(args.func)

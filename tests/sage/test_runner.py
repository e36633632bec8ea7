"""The synchronous runner: rates from the services' own configs, path length from the navigation's reports."""

from __future__ import annotations

import math

import pytest

from sage.runner import SyncRunner, stage_rates
from sage.scenes.generator import generate_scene
from sage.stack import StackConfig, build_cores


def test_stage_rates_are_the_services_own_rates() -> None:
    config = StackConfig.model_validate({"scorer": {"rate_hz": 4.0}, "coordinator": {"tick_rate_hz": 2.5}})
    rates = stage_rates(config)
    assert rates["scorer"] == 4.0 and rates["coordinator"] == 2.5
    assert rates["detector"] == config.detector.rate_hz and rates["camera"] == config.sim.camera.rate_hz
    assert rates["memory"] == config.memory.integrate_rate_hz
    assert rates["map"] == config.sim.mapping.publish_rate_hz


def test_a_bad_step_is_refused() -> None:
    scene = generate_scene(1)
    with pytest.raises(ValueError, match="step_s"):
        SyncRunner(build_cores(StackConfig(), scene, seed=0), step_s=0.0)


@pytest.mark.slow
def test_runner_uses_the_detector_rate_and_measures_the_path_the_base_drove() -> None:
    scene = generate_scene(1)
    config = StackConfig.model_validate({"detector": {"rate_hz": 1.0}})
    cores = build_cores(config, scene, seed=0)
    start_path = cores.sim.path_length_m
    run = SyncRunner(cores).run_query("bed", time_limit_s=20.0)
    # 1 Hz detection over the query's sim time (the first frame is detected at once)
    assert abs(run.detector_frames - math.floor(run.sim_time_s) - 1) <= 1
    assert run.record.settled and run.path_length_m > 0.5
    # the sum of what each action reported equals the simulator's own odometer
    assert math.isclose(run.path_length_m, cores.sim.path_length_m - start_path, rel_tol=1e-9)


@pytest.mark.slow
def test_rendering_only_consumed_frames_changes_nothing_the_stages_see() -> None:
    """A 5 Hz camera read by stages at 2, 1 and 0.5 Hz: the frame of tick 0.4 s is scored at 0.5 s."""
    scene = generate_scene(1)
    config = StackConfig.model_validate(
        {
            "sim": {"renderer": "raster", "camera": {"rate_hz": 5.0}},
            "scorer": {"rate_hz": 2.0},
            "detector": {"rate_hz": 1.0},
            "memory": {"integrate_rate_hz": 0.5},
        }
    )
    runs = {
        policy: SyncRunner(build_cores(config, scene, seed=0), render=policy).run_query(
            "bed", time_limit_s=6.0
        )
        for policy in ("camera", "consumed")
    }
    every, consumed = runs["camera"], runs["consumed"]
    assert every.frames_rendered == every.camera_ticks == consumed.camera_ticks
    # read: the ticks at 0.0 and 0.4 s of each second (the scorer at 0 and 0.5 s, the others at 0 s)
    assert consumed.frames_rendered < 0.5 * every.frames_rendered
    assert consumed.trajectory == every.trajectory and consumed.status == every.status
    assert (consumed.detector_frames, consumed.keyframes) == (every.detector_frames, every.keyframes)
    assert consumed.record.path_length_m == every.record.path_length_m
    with pytest.raises(ValueError, match="render must be one of"):
        SyncRunner(build_cores(StackConfig(), scene, seed=0), render="sometimes")  # type: ignore[arg-type]

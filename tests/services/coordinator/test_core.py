"""The coordinator core driven end to end by scripted sources (behavior tree, section 3.6, appendix A)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.services.coordinator.commands import (
    CancelCommand,
    CaptureCommand,
    GotoCommand,
    MemoryQueryCommand,
    PublishPromptCommand,
    SpinCommand,
)
from sage.services.coordinator.config import CoordinatorConfig, FusionConfig
from sage.services.coordinator.core import CoordinatorCore
from sage.services.coordinator.nodes import memory_node
from sage.services.coordinator.observations import DetectionObservation, SimilarityObservation


def detector_only() -> CoordinatorConfig:
    """Fusion by the detector alone, so s_fused equals the scripted confidence exactly."""
    return CoordinatorConfig(fusion=FusionConfig(variant="detector"))


def test_sustained_detection_leads_to_approach_realign_and_verification(harness):
    core = CoordinatorCore(detector_only())
    bed = harness.obj((6.0, 3.0), lambda w: 0.9)
    world = harness.world(
        core, harness.room(8.0, 6.0), (1.5, 3.0, 0.0), objects=[bed], arrival_yaw_offset_rad=0.8
    )
    core.start_task("t1", "bed", now_s=0.0)

    assert world.run_until(lambda w: not core.running, max_s=60.0)
    status = core.status()
    assert status.outcome == "found"
    assert status.found_position is not None
    assert math.dist(status.found_position[:2], bed.xy) < 1e-6

    # The approach was sent only after one sustained second of detections above the soft threshold.
    first_detection = world.detections_sent[0]
    approaches = [
        (t, c) for t, c in world.of_type(GotoCommand) if math.dist((c.x_m, c.y_m), bed.xy) <= 1.0 + 1e-9
    ]
    t_goto, goto = approaches[0]
    assert t_goto >= first_detection + 1.0
    # ApproachPoseAdjustor: a free cell 0.6 to 1.0 m from the object, on the robot's side, facing it.
    distance = math.dist((goto.x_m, goto.y_m), bed.xy)
    assert 0.6 <= distance <= 1.0
    assert goto.x_m < bed.xy[0]
    assert abs(math.atan2(bed.xy[1] - goto.y_m, bed.xy[0] - goto.x_m) - goto.yaw_rad) < 1e-9

    # The robot arrived 0.8 rad off, so it realigns by about -0.8 rad before verifying.
    spins_after = [(t, c) for t, c in world.of_type(SpinCommand) if t > t_goto]
    _, realign = spins_after[0]
    assert realign.angle_rad == pytest.approx(-0.8, abs=0.05)

    # Verification used a detection received after the realignment finished, then the image was captured.
    t_realigned = next(t for t, action_id, _ in world.finished if action_id == realign.action_id)
    t_capture, capture = world.of_type(CaptureCommand)[0]
    assert any(t_realigned <= t <= t_capture for t in world.detections_sent)
    assert capture.prompt == "bed" and capture.score == pytest.approx(0.9)


def test_failed_verification_returns_to_exploring(harness):
    core = CoordinatorCore(detector_only())
    # Above the soft threshold (0.6) from afar, below the hard one (0.8) once there.
    chair = harness.obj((6.0, 3.0), lambda w: 0.7)
    world = harness.world(
        core, harness.room(8.0, 6.0), (1.5, 3.0, 0.0), objects=[chair], arrival_yaw_offset_rad=0.8
    )
    core.start_task("t1", "chair", now_s=0.0, time_limit_s=40.0)

    assert world.run_until(lambda w: core.status().n_rejected_detections == 1, max_s=30.0)
    t_rejected = world.now_s
    assert core.running
    world.run_until(lambda w: w.now_s > t_rejected + 3.0, max_s=40.0)
    after = [c for t, c in world.commands if t >= t_rejected]
    assert core.status().phase in ("exploring", "observing")
    assert any(isinstance(c, GotoCommand | SpinCommand) for c in after)
    # No second approach: the rejected track would need s_fused >= 0.8 to be tried again.
    assert not any(isinstance(c, GotoCommand) and math.dist((c.x_m, c.y_m), chair.xy) <= 1.0 for c in after)
    assert not world.of_type(CaptureCommand)


@pytest.mark.parametrize("verification", [True, False])
def test_single_stage_confirmation_declares_on_arrival(harness, verification):
    """0.85 from afar, 0.5 up close: the two-stage tree rejects it at the hard threshold, VLFM's
    single stage (``detection.verification: false``, soft = hard = 0.8, no sustain time) declares it."""
    config = CoordinatorConfig.model_validate(
        {
            "fusion": {"variant": "detector"},
            "detection": {
                "soft_threshold": 0.8,
                "hard_threshold": 0.8,
                "sustained_s": 0.0,
                "verification": verification,
            },
        }
    )
    core = CoordinatorCore(config)
    sink = harness.obj((6.0, 3.0), lambda w: 0.85 if math.dist(w.pose[:2], (6.0, 3.0)) > 1.5 else 0.5)
    world = harness.world(core, harness.room(8.0, 6.0), (1.5, 3.0, 0.0), objects=[sink])
    core.start_task("t1", "toilet", now_s=0.0, time_limit_s=40.0)
    if verification:
        assert world.run_until(lambda w: core.status().n_rejected_detections == 1, max_s=30.0)
        assert not world.of_type(CaptureCommand)
    else:
        assert world.run_until(lambda w: not core.running, max_s=30.0)
        assert core.status().outcome == "found"
        assert core.status().n_rejected_detections == 0


def test_no_frontiers_and_no_memory_ends_the_task_as_not_found(harness):
    core = CoordinatorCore()
    world = harness.world(core, harness.room(2.5, 2.5), (1.25, 1.25, 0.0))
    core.start_task("t1", "toilet", now_s=0.0)

    assert world.run_until(lambda w: not core.running, max_s=60.0)
    status = core.status()
    assert status.outcome == "not_found"
    assert "no frontiers" in status.reason
    # It looked around first (a full turn in equal steps) instead of giving up at once.
    turned = sum(c.angle_rad for _, c in world.of_type(SpinCommand))
    assert turned >= 2.0 * math.pi - 1e-6
    assert not core.world.frontier_nodes


def test_missing_memory_source_degrades_instead_of_stopping(harness):
    core = CoordinatorCore()
    core.set_source_alive("memory", False)
    sofa = harness.obj((6.0, 3.0), lambda w: 0.5)
    world = harness.world(
        core,
        harness.room(16.0, 6.0),
        (1.5, 3.0, 0.0),
        objects=[sofa],
        memory_nodes=[(7, (6.0, 3.0, 0.5), 0.9)],
    )
    core.start_task("t1", "sofa", now_s=0.0, time_limit_s=20.0)
    world.run_until(lambda w: w.now_s >= 10.0, max_s=10.0)

    status = core.status()
    assert status.sources_alive["memory"] is False
    assert core.running and status.phase != "done"
    assert not world.of_type(MemoryQueryCommand)
    assert world.of_type(GotoCommand) or world.of_type(SpinCommand)
    # Detections are fused without the memory term: s_mem is not part of the product.
    tracks = list(core.world.detections.tracks.values())
    assert tracks and all(t.s_mem == 0.0 for t in tracks)
    for t in tracks:
        assert t.s_fused == pytest.approx(1.0 - (1.0 - t.s_det) * (1.0 - t.s_map))

    core.set_source_alive("memory", True)
    world.advance()
    assert world.of_type(MemoryQueryCommand)[0][1] == MemoryQueryCommand("sofa", 10)
    assert core.world.memory_nodes and core.world.memory_nodes[0].node_id == 7


def test_memory_is_queried_periodically_with_the_target_prompt(harness):
    core = CoordinatorCore()
    world = harness.world(core, harness.room(8.0, 6.0), (1.5, 3.0, 0.0))
    core.start_task("t1", "tv", zero_shot_prompt="a living room", now_s=0.0)
    world.run_until(lambda w: w.now_s >= 5.0, max_s=5.0)
    times = [t for t, _ in world.of_type(MemoryQueryCommand)]
    assert times == pytest.approx([0.1, 2.1, 4.1])
    assert world.of_type(PublishPromptCommand)[0][1] == PublishPromptCommand("t1", "tv", "a living room")


def test_time_limit_ends_the_task_and_cancels_navigation(harness):
    core = CoordinatorCore()
    world = harness.world(core, harness.room(12.0, 6.0), (1.0, 3.0, 0.0), speed_m_s=0.05)
    core.start_task("t1", "plant", now_s=0.0, time_limit_s=5.0)
    assert world.run_until(lambda w: not core.running, max_s=10.0)
    assert core.status().outcome == "timeout"
    assert world.now_s == pytest.approx(5.0)
    last_tick = [c for t, c in world.commands if t == world.now_s]
    assert any(isinstance(c, CancelCommand) for c in last_tick)


def test_navigation_failure_blacklists_the_node_and_goes_on(harness):
    core = CoordinatorCore()
    world = harness.world(core, harness.room(10.0, 6.0), (1.0, 3.0, 0.0), fail_gotos=1)
    core.start_task("t1", "bed", now_s=0.0, time_limit_s=30.0)
    assert world.run_until(lambda w: any(state == "failed" for *_, state in w.finished), max_s=30.0)
    t_failed = world.now_s
    assert len(core.world.blacklist) == 1
    blacklisted = core.world.blacklist[0]
    assert world.run_until(lambda w: any(t > t_failed for t, _ in w.of_type(GotoCommand)), max_s=30.0)
    assert core.running
    radius = core.config.behavior.blacklist_radius_m
    assert all(math.dist(n.xy, blacklisted) > radius for n in core.world.candidates)


def test_a_new_task_resets_the_per_task_maps_but_keeps_the_memory_service_in_charge(harness):
    core = CoordinatorCore(detector_only())
    bed = harness.obj((6.0, 3.0), lambda w: 0.9)
    world = harness.world(core, harness.room(8.0, 6.0), (1.5, 3.0, 0.0), objects=[bed])
    core.start_task("t1", "bed", now_s=0.0)
    assert world.run_until(lambda w: not core.running, max_s=60.0)
    assert core.world.value_map.confidence().max() > 0.0

    core.start_task("t2", "toilet", now_s=world.now_s)
    assert core.world.value_map.confidence().max() == 0.0
    assert len(core.world.exploration.poses) == 1
    assert not core.world.detections.tracks
    world.advance()
    assert world.of_type(MemoryQueryCommand)[-1][1].prompt == "toilet"


def test_starting_a_task_while_one_runs_cancels_the_old_goal(harness):
    core = CoordinatorCore()
    world = harness.world(core, harness.room(12.0, 6.0), (1.0, 3.0, 0.0), speed_m_s=0.05)
    core.start_task("t1", "bed", now_s=0.0)
    world.run_until(lambda w: bool(w.of_type(GotoCommand)), max_s=10.0)
    goto = world.of_type(GotoCommand)[0][1]
    core.start_task("t2", "sink", now_s=world.now_s)
    commands = world.advance()
    assert CancelCommand(goto.action_id) in commands
    assert core.on_action_result(goto.action_id, "canceled") is False


def test_inputs_are_validated_at_the_boundary():
    core = CoordinatorCore()
    with pytest.raises(ValueError, match="int8"):
        core.on_occupancy(np.zeros((4, 4), dtype=np.float32), 0.05, (0.0, 0.0))
    with pytest.raises(ValueError, match="-1, 0 or 100"):
        core.on_occupancy(np.full((4, 4), 50, dtype=np.int8), 0.05, (0.0, 0.0))
    with pytest.raises(ValueError, match="finite"):
        core.on_pose(float("nan"), 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="source must be one of"):
        core.set_source_alive("lidar", False)
    with pytest.raises(ValueError, match="action state"):
        core.on_action_result("x", "done")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="thresholds"):
        core.start_task("t", "bed", soft_threshold=0.9, hard_threshold=0.8)
    core.on_occupancy(np.zeros((40, 40), dtype=np.int8), 0.05, (0.0, 0.0))
    core.start_task("t", "bed", zero_shot_prompt="a bedroom", now_s=10.0)
    with pytest.raises(ValueError, match="expected 2 similarity values"):
        core.on_similarity(SimilarityObservation.facing([0.3], 1.0, 1.0, 0.0, 10.0))
    with pytest.raises(ValueError, match="finite"):
        SimilarityObservation.facing([0.3, np.inf], 1.0, 1.0, 0.0, 10.0)
    with pytest.raises(ValueError, match=r"confidence must be a finite number in \[0, 1\]"):
        DetectionObservation(1, (1.0, 1.0, 0.0), 1.5)
    with pytest.raises(ValueError, match="3 finite numbers"):
        memory_node(1, (1.0, 1.0), 0.5)
    with pytest.raises(ValueError, match="path_length_m must not be negative"):
        core.on_action_result("x", "succeeded", path_length_m=-1.0)
    # Stale or foreign inputs are ignored rather than rejected.
    assert core.on_similarity(SimilarityObservation.facing([0.3, 0.3], 1.0, 1.0, 0.0, 9.0)) is False
    foreign = SimilarityObservation.facing([0.3, 0.3], 1.0, 1.0, 0.0, 10.5, prompts=["chair", "x"])
    assert core.on_similarity(foreign) is False
    own = SimilarityObservation.facing([0.3, 0.3], 1.0, 1.0, 0.0, 10.5, prompts=["bed", "a bedroom"])
    assert core.on_similarity(own) is True
    assert core.on_detections([DetectionObservation(1, (1.0, 1.0, 0.0), 0.5)], 9.9) is False
    assert core.on_action_result("never-sent", "succeeded") is False


def test_status_before_any_task_is_idle():
    status = CoordinatorCore().status()
    assert status.outcome == "idle" and status.phase == "idle" and not status.done
    assert status.sources_alive == {"scorer": True, "detector": True, "memory": True}


def test_task_record_sums_the_path_the_navigation_reports_cancelled_goals_included(harness):
    core = CoordinatorCore()
    assert core.record() is None
    world = harness.world(core, harness.room(12.0, 6.0), (1.0, 3.0, 0.0), speed_m_s=0.05)
    core.start_task("t1", "bed", now_s=0.0)
    world.run_until(lambda w: bool(w.of_type(GotoCommand)), max_s=10.0)
    goto = world.of_type(GotoCommand)[0][1]
    assert goto.nav_timeout_s == core.config.behavior.nav_goto_timeout_s
    core.cancel_task(world.now_s)
    assert CancelCommand(goto.action_id) in core.tick(world.now_s)
    record = core.record()
    assert record is not None and record.outcome == "canceled" and not record.settled
    # the cancelled goal's reply still arrives, with the metres the base drove before it stopped
    assert (
        core.on_action_result(goto.action_id, "canceled", "cancelled by request", path_length_m=0.35) is False
    )
    record = core.record()
    assert record is not None and record.settled
    assert record.path_length_m == 0.35
    assert record.start_pose == (1.0, 3.0, 0.0) and record.task_id == "t1" and record.prompt == "bed"


def test_viewers_get_the_running_searchs_value_map_and_weighed_nodes_only(harness):
    core = CoordinatorCore()
    assert core.published_map() is None  # no search: nothing to show
    sofa = harness.obj((6.0, 3.0), lambda w: 0.5)
    world = harness.world(core, harness.room(8.0, 6.0), (1.5, 3.0, 0.0), objects=[sofa])
    core.start_task("t1", "sofa", now_s=0.0)
    world.run_until(lambda w: bool(core.world.candidates), max_s=30.0)
    published = core.published_map()
    assert published is not None and (published.task_id, published.prompt) == ("t1", "sofa")
    assert published.value.shape == published.confidence.shape == core.world.geometry.shape
    assert published.confidence.max() > 0.0
    np.testing.assert_array_equal(published.value, core.world.value_map.values(0))
    nodes = core.published_nodes()
    assert nodes[: len(core.world.candidates)] == core.world.candidates
    core.cancel_task(world.now_s)
    assert core.published_map() is None

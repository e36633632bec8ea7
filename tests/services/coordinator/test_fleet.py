"""Coordinated search (docs/concepts.md): the claim table, goal selection around claims, found-by-other."""

from __future__ import annotations

import math

import pytest
from pydantic import ValidationError

from sage.services.coordinator.commands import CancelCommand, GotoCommand
from sage.services.coordinator.config import CoordinatorConfig, FusionConfig
from sage.services.coordinator.core import CoordinatorCore
from sage.services.coordinator.fleet import Alignment, ClaimTable, FleetConfig, FleetState, OutgoingClaim
from sage.services.coordinator.results import search_result


def fleet_config(**fleet: object) -> CoordinatorConfig:
    return CoordinatorConfig(fleet=FleetConfig(enabled=True, **fleet))  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------------- claim table


def test_a_claim_lives_its_ttl_after_it_was_last_heard_and_renewal_extends_it():
    table = ClaimTable("r1", claim_radius_m=1.0)
    assert table.hear("r2", "t", (3.0, 1.0, 0.0), since_s=0.0, ttl_s=3.0, now_s=10.0)
    assert [c.robot_id for c in table.live(13.0)] == ["r2"]
    assert table.hear("r2", "t", (3.0, 1.0, 0.0), since_s=0.0, ttl_s=3.0, now_s=12.0)
    assert table.live(15.0) and table.excluded(15.0, None).tolist() == [[3.0, 1.0]]
    assert table.live(15.1) == [] and table.excluded(15.1, None).shape == (0, 2)


def test_a_release_or_a_lost_liveliness_drops_the_claim_at_once():
    table = ClaimTable("r1", claim_radius_m=1.0)
    table.hear("r2", "t", (3.0, 1.0, 0.0), 0.0, 30.0, 0.0)
    table.hear("r3", "t", (5.0, 1.0, 0.0), 0.0, 30.0, 0.0)
    table.robot_gone("r2")
    assert [c.robot_id for c in table.live(1.0)] == ["r3"]
    table.hear("r3", "t", None, 0.0, 30.0, 1.0)
    assert table.live(1.0) == []


def test_own_claims_are_ignored():
    table = ClaimTable("r1", claim_radius_m=1.0)
    assert not table.hear("r1", "t", (3.0, 1.0, 0.0), 0.0, 3.0, 0.0)
    assert table.live(0.0) == []


def test_of_two_claims_on_one_place_the_earlier_keeps_it():
    table = ClaimTable("r1", claim_radius_m=1.0)
    table.hear("r2", "t", (3.0, 1.0, 0.0), since_s=5.0, ttl_s=3.0, now_s=6.0)
    # r1 claimed a place 0.5 m away at 4 s: r2's later claim does not push it off.
    assert table.excluded(6.0, ((3.5, 1.0, 0.0), 4.0)).shape == (0, 2)
    # r1 claimed it at 5.5 s: r2 came first, so the place is excluded for r1.
    assert table.excluded(6.0, ((3.5, 1.0, 0.0), 5.5)).tolist() == [[3.0, 1.0]]
    # Same time: the smaller robot id keeps it (r1 < r2), so exactly one gives way.
    assert table.excluded(6.0, ((3.5, 1.0, 0.0), 5.0)).shape == (0, 2)
    # A claim far from r1's own always excludes its place.
    assert table.excluded(6.0, ((8.0, 1.0, 0.0), 0.0)).tolist() == [[3.0, 1.0]]


def test_alignment_maps_the_robot_frame_into_the_common_frame_and_back():
    align = Alignment.from_config(FleetConfig(map_from_robot=(2.0, 1.0, 90.0)))
    assert align.to_common((1.0, 0.0, 0.4)) == pytest.approx((2.0, 2.0, 0.4))
    assert align.to_robot(align.to_common((0.3, -1.2, 0.0))) == pytest.approx((0.3, -1.2, 0.0))
    state = FleetState("r1", FleetConfig(enabled=True, map_from_robot=(2.0, 1.0, 90.0)))
    state.table.hear("r2", "t", (2.0, 2.0, 0.0), 0.0, 3.0, 0.0)
    assert state.excluded_xy(0.0)[0].tolist() == pytest.approx([1.0, 0.0])


def test_a_claim_is_sent_at_once_renewed_every_period_and_released_once():
    state = FleetState("r1", FleetConfig(enabled=True, claim_period_s=1.0, claim_ttl_s=3.0))
    assert state.outgoing("t", "sofa", None, "frontier", 0.0) is None
    first = state.outgoing("t", "sofa", (1.0, 2.0, 0.0), "frontier", 0.2)
    assert first is not None and first.position == (1.0, 2.0, 0.0) and first.since_s == 0.2
    assert first.ttl_s == 3.0
    assert state.outgoing("t", "sofa", (1.0, 2.0, 0.0), "frontier", 0.8) is None
    renewal = state.outgoing("t", "sofa", (1.0, 2.0, 0.0), "frontier", 1.2)
    assert renewal is not None and renewal.since_s == 0.2
    moved = state.outgoing("t", "sofa", (4.0, 2.0, 0.0), "memory", 1.3)
    assert moved is not None and moved.since_s == 1.3 and moved.source == "memory"
    release = state.outgoing("t", "sofa", None, "frontier", 1.4)
    assert release is not None and release.position is None
    assert state.outgoing("t", "sofa", None, "frontier", 3.0) is None


def test_a_claim_renewed_no_faster_than_it_expires_is_refused():
    with pytest.raises(ValidationError, match="must be below claim_ttl_s"):
        FleetConfig(claim_period_s=3.0, claim_ttl_s=3.0)


# ------------------------------------------------------------------------------------------- selection


def drive(world, until, max_s: float, sent: list[OutgoingClaim]) -> bool:
    """Step the scripted world like the adapter: after each tick, collect the claim the core sends."""

    def step(w) -> bool:
        claim = w.core.fleet_claim(w.now_s)
        if claim is not None:
            sent.append(claim)
        return until(w)

    return world.run_until(step, max_s=max_s)


def first_goal(harness, core: CoordinatorCore, sent: list[OutgoingClaim], speed_m_s: float = 1.0):
    world = harness.world(core, harness.room(24.0, 6.0), (12.0, 3.0, 0.0), speed_m_s=speed_m_s)
    core.start_task("t1", "sofa", now_s=0.0, time_limit_s=60.0)
    assert drive(world, lambda w: bool(w.of_type(GotoCommand)), 30.0, sent)
    return world


def test_selection_skips_a_goal_another_robot_claimed(harness):
    alone, sent = CoordinatorCore(fleet_config()), []
    world = first_goal(harness, alone, sent)
    chosen = alone._bb.claim
    assert chosen is not None and chosen.source == "frontier"
    # The claim went out on the tick that sent the goto, in the common frame (identity here).
    assert [c.position for c in sent] == [chosen.position]
    assert sent[0].since_s == world.of_type(GotoCommand)[0][0]

    other = CoordinatorCore(fleet_config(), robot_id="r2")
    other.fleet.table.hear("robot0", "t0", chosen.position, since_s=0.0, ttl_s=600.0, now_s=0.0)
    first_goal(harness, other, [])
    radius = other.config.fleet.claim_radius_m
    assert other._bb.claim is not None
    assert math.dist(other._bb.claim.xy, chosen.xy) > radius
    assert all(math.dist(n.xy, chosen.xy) > radius for n in other.world.candidates)


def test_a_robot_gives_way_when_an_earlier_claim_of_its_goal_arrives(harness):
    core, sent = CoordinatorCore(fleet_config(), robot_id="r2"), []
    world = first_goal(harness, core, sent, speed_m_s=0.2)
    goto = world.of_type(GotoCommand)[0][1]
    goal = core._bb.claim
    assert goal is not None
    core.fleet.table.hear("r1", "t0", goal.position, since_s=0.0, ttl_s=600.0, now_s=world.now_s)
    replan = core.config.behavior.replan_period_s
    assert drive(world, lambda w: bool(w.of_type(CancelCommand)), world.now_s + replan + 0.5, sent)
    assert world.of_type(CancelCommand)[0][1].action_id == goto.action_id
    assert sent[-1].position is None  # released with the cancel
    assert drive(world, lambda w: len(w.of_type(GotoCommand)) > 1, world.now_s + 30.0, sent)
    assert (
        core._bb.claim is not None
        and math.dist(core._bb.claim.xy, goal.xy) > core.config.fleet.claim_radius_m
    )


def test_nodes_other_robots_hold_do_not_end_the_search_and_come_back_when_claims_expire(harness):
    core = CoordinatorCore(fleet_config(), robot_id="r2")
    for i, x in enumerate((13.3, 18.8, 5.2, 10.7)):  # every frontier of the corridor, claimed at 0 s
        core.fleet.table.hear(f"r{i + 3}", "t0", (x, 3.0, 0.0), since_s=0.0, ttl_s=12.0, now_s=0.0)
    world = harness.world(core, harness.room(24.0, 6.0), (12.0, 3.0, 0.0))
    core.start_task("t1", "sofa", now_s=0.0, time_limit_s=60.0)
    grace = core.config.behavior.no_nodes_grace_s
    assert not world.run_until(lambda w: bool(w.of_type(GotoCommand)), max_s=12.0)
    assert core.running and core.world.held_by_fleet > 0 and 3 * grace < 12.0
    assert world.run_until(lambda w: bool(w.of_type(GotoCommand)), max_s=13.0)  # the claims expired


def test_a_single_robot_claims_nothing_and_ignores_fleet_messages(harness):
    core, sent = CoordinatorCore(), []
    first_goal(harness, core, sent)
    assert core._bb.claim is not None  # the goal is known, but nothing goes out
    assert sent == []
    assert not core.on_fleet_found("r2", "sofa", (1.0, 1.0, 0.0), 1.0)
    assert core.running


# ------------------------------------------------------------------------------------------- found by other


def test_a_target_found_by_another_robot_ends_the_same_query(harness):
    core, sent = CoordinatorCore(fleet_config(map_from_robot=(1.0, 0.0, 0.0)), robot_id="r2"), []
    world = first_goal(harness, core, sent)
    assert sent[-1].position is not None
    assert not core.on_fleet_found("r2", "sofa", (4.0, 2.0, 0.0), world.now_s)  # its own
    assert not core.on_fleet_found("r1", "tv", (4.0, 2.0, 0.0), world.now_s)  # another query
    assert core.running
    assert core.on_fleet_found("r1", "  Sofa ", (4.0, 2.0, 0.5), world.now_s)
    status = core.status()
    assert (status.outcome, status.reason) == ("found_by_other", "found by robot r1")
    assert status.found_position == pytest.approx((3.0, 2.0, 0.5))  # r1's find in r2's own map frame
    world.advance()  # the tick after carries out the cancel of the running goal
    assert world.of_type(CancelCommand)
    release = core.fleet_claim(world.now_s)
    assert release is not None and release.position is None
    record = core.record()
    assert record is not None and record.found_position == pytest.approx((3.0, 2.0, 0.5))
    result = search_result(record, (0.0, 0.0, 0.0), None)
    assert (result.outcome, result.reason) == ("found_by_other", "found by robot r1")
    assert not core.on_fleet_found("r3", "sofa", (4.0, 2.0, 0.0), world.now_s)  # already over


def test_a_robot_that_confirms_its_target_announces_it_once_in_the_common_frame(harness):
    config = CoordinatorConfig(
        fusion=FusionConfig(variant="detector"),
        fleet=FleetConfig(enabled=True, map_from_robot=(0.0, 1.0, 0.0)),
    )
    core = CoordinatorCore(config, robot_id="r1")
    bed = harness.obj((6.0, 3.0), lambda w: 0.9)
    world = harness.world(core, harness.room(8.0, 6.0), (1.5, 3.0, 0.0), objects=[bed])
    core.start_task("t1", "bed", now_s=0.0)
    assert world.run_until(lambda w: not core.running, max_s=60.0)
    assert core.status().outcome == "found"
    found = core.take_found()
    assert found is not None and (found.task_id, found.prompt) == ("t1", "bed")
    assert found.position[:2] == pytest.approx((6.0, 4.0))
    assert core.take_found() is None

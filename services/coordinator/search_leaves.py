"""The leaves of the SAGE search tree (thesis appendix A): conditions, sync actions and stateful actions.

Leaves are thin: the numbers come from :class:`~.world.SearchWorld`, the commands go through
:class:`~.commands.ActionBook`, and the tree that arranges them is in :mod:`.search_tree`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np

from sage.common.geometry.frames import wrap_angle

from .behavior_tree import Decorator, Node, StatefulAction, Status
from .commands import CaptureCommand, PublishPromptCommand
from .nodes import SearchNode
from .search_blackboard import Phase, SearchBlackboard

log = logging.getLogger(__name__)


def split_spin(angle_rad: float, max_step_rad: float) -> list[float]:
    """A relative turn as equal steps no larger than ``max_step_rad`` (no step is ambiguous)."""
    if abs(angle_rad) < 1e-6:
        return []
    n = math.ceil(abs(angle_rad) / max_step_rad - 1e-9)
    return [angle_rad / n] * n


# ------------------------------------------------------------------------------------------- conditions


def within_time_limit(bb: SearchBlackboard) -> bool:
    """The termination condition on the task's time budget; failing it ends the task as a timeout."""
    if bb.now_s - bb.task.start_s < bb.task.time_limit_s:
        return True
    bb.outcome, bb.reason = "timeout", f"time limit of {bb.task.time_limit_s:.0f} s reached"
    return False


def detection_sustained(bb: SearchBlackboard) -> bool:
    """A fused detection above the soft threshold for the sustained time (thesis: one second)."""
    track = bb.world.detection_candidate(bb.now_s, bb.task.hard_threshold)
    if track is None:
        return False
    bb.target_track = track.track_id
    return True


# ------------------------------------------------------------------------------------------- sync actions


def publish_prompt(bb: SearchBlackboard) -> bool:
    """Tell scorer, detector and memory what to look for (``task/prompt``)."""
    bb.actions.emit(PublishPromptCommand(bb.task.task_id, bb.task.prompt, bb.task.zero_shot_prompt))
    return True


def select_exploration_node(bb: SearchBlackboard) -> bool:
    """The highest-valued exploration-memory node; FAILURE when none, exhaustion after a grace period.

    Nodes that only other robots' claims hold back do not exhaust the search: it waits for them.
    """
    candidates = bb.world.candidates
    if candidates:
        bb.explore_target = candidates[0]
        bb.no_candidates_since_s = None
        return True
    if bb.world.held_by_fleet:
        bb.no_candidates_since_s = None
        return False
    if bb.no_candidates_since_s is None:
        bb.no_candidates_since_s = bb.now_s
    if bb.now_s - bb.no_candidates_since_s >= bb.config.behavior.no_nodes_grace_s:
        bb.exhausted = True
        bb.outcome, bb.reason = "not_found", "no frontiers and no memory nodes left"
    return False


def capture_image(bb: SearchBlackboard) -> bool:
    """Ask the runtime to keep the current image as evidence (the thesis' SaveImageAction)."""
    node = bb.target_node()
    if node is None:
        return False
    bb.actions.emit(CaptureCommand(bb.task.task_id, bb.task.prompt, node.position, node.score))
    return True


def mark_found(bb: SearchBlackboard) -> bool:
    """Record the confirmed target; ``RepeatUntil`` then ends the search with success."""
    node = bb.target_node()
    if node is None:
        return False
    bb.found = node
    bb.outcome = "found"
    bb.reason = f"'{bb.task.prompt}' confirmed at s_fused {node.score:.2f}"
    return True


def _reject_target(bb: SearchBlackboard, why: str) -> None:
    """Note a failed confirmation attempt (its track's attempt was counted when the approach started)."""
    log.info("detection track %s rejected: %s", bb.target_track, why)
    if bb.target_track is not None:
        bb.rejected_tracks.append(bb.target_track)


# ------------------------------------------------------------------------------------------- stateful leaves


class WaitForInputs(StatefulAction[SearchBlackboard]):
    """RUNNING until a SLAM grid and a pose have arrived."""

    def on_start(self, bb: SearchBlackboard) -> Status:
        return self.on_running(bb)

    def on_running(self, bb: SearchBlackboard) -> Status:
        if bb.world.occupancy is not None and bb.world.pose is not None:
            return Status.SUCCESS
        bb.phase = "starting"
        return Status.RUNNING


class ApproachPoseAdjustor(Decorator[SearchBlackboard]):
    """Computes a reachable goal pose for a node (see approach.py) before its child navigates there."""

    def __init__(
        self,
        name: str,
        child: Node[SearchBlackboard],
        target: Callable[[SearchBlackboard], SearchNode | None],
    ) -> None:
        super().__init__(name, child)
        self._target = target

    def _tick(self, bb: SearchBlackboard) -> Status:
        if not self.running:
            node = self._target(bb)
            if node is None:
                return Status.FAILURE
            bb.goal_node = node
            bb.goal = bb.world.goal_for(node)
        return self.child.tick(bb)


class _Navigate(StatefulAction[SearchBlackboard]):
    """Sends the blackboard's goal to ``nav/goto`` and waits for the result."""

    phase: Phase = "exploring"

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self._action_id: str | None = None

    def on_start(self, bb: SearchBlackboard) -> Status:
        if bb.goal is None:
            return Status.FAILURE
        self._action_id = bb.actions.goto(
            bb.goal.x_m,
            bb.goal.y_m,
            bb.goal.yaw_rad,
            bb.now_s,
            bb.config.behavior.goto_timeout_s,
            bb.config.behavior.nav_goto_timeout_s,
        )
        bb.phase = self.phase
        self.started(bb)
        return Status.RUNNING

    def on_running(self, bb: SearchBlackboard) -> Status:
        assert self._action_id is not None
        result = bb.actions.poll(self._action_id, bb.now_s)
        if result is None:
            return self.review(bb)
        state, reason = result
        if state == "succeeded":
            self.arrived(bb)
            return Status.SUCCESS
        self.failed(bb, f"{state}: {reason}")
        return Status.FAILURE

    def on_halted(self, bb: SearchBlackboard) -> None:
        if self._action_id is not None:
            bb.actions.cancel(self._action_id)

    def stop_early(self, bb: SearchBlackboard) -> Status:
        """Cancel the goal and report SUCCESS: the reason to go there has gone."""
        self.on_halted(bb)
        return Status.SUCCESS

    def started(self, bb: SearchBlackboard) -> None:
        """Hook: the goal was sent."""

    def review(self, bb: SearchBlackboard) -> Status:
        """Hook: called every tick while the goal runs; RUNNING to carry on."""
        return Status.RUNNING

    def arrived(self, bb: SearchBlackboard) -> None:
        """Hook: the goal was reached."""

    def failed(self, bb: SearchBlackboard, why: str) -> None:
        """Hook: navigation failed, timed out or was canceled by the navigation stack."""


class GoToDetection(_Navigate):
    """Navigate to the approach pose of the detection being confirmed; counts one attempt on it."""

    phase: Phase = "approaching"

    def started(self, bb: SearchBlackboard) -> None:
        track = bb.world.detections.tracks.get(bb.target_track) if bb.target_track is not None else None
        if track is not None:
            track.attempts += 1

    def failed(self, bb: SearchBlackboard, why: str) -> None:
        _reject_target(bb, f"approach failed ({why})")


class GoToExplorationNode(_Navigate):
    """Navigate toward the chosen exploration-memory node; reached or failed nodes are not chosen again.

    While driving, the goal is reviewed every ``replan_period_s``: if the node is no longer a candidate
    (its frontier was explored away, or relevance suppressed it) or another node now scores at least
    ``1 + switch_hysteresis`` times as much, the goal is cancelled and the branch succeeds, so the next
    cycle chooses again. The hysteresis (with w_prox, eq. 27) keeps the robot from dithering. The node
    is the blackboard's ``claim`` while the robot drives there (what a fleet coordinator claims; another
    robot's earlier claim of the same place removes the node from the candidates, so the review gives
    way).
    """

    phase: Phase = "exploring"

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self._next_review_s = 0.0

    def started(self, bb: SearchBlackboard) -> None:
        self._next_review_s = bb.now_s + bb.config.behavior.replan_period_s
        bb.claim = bb.goal_node

    def on_halted(self, bb: SearchBlackboard) -> None:
        super().on_halted(bb)
        bb.claim = None

    def review(self, bb: SearchBlackboard) -> Status:
        if bb.now_s < self._next_review_s or bb.goal_node is None:
            return Status.RUNNING
        self._next_review_s = bb.now_s + bb.config.behavior.replan_period_s
        target = bb.goal_node
        current = next(
            (n for n in bb.world.candidates if n.source == target.source and n.node_id == target.node_id),
            None,
        )
        if current is None:
            log.debug("exploration target %s %d is gone; choosing again", target.source, target.node_id)
            return self.stop_early(bb)
        best = bb.world.candidates[0]
        if best is not current and best.score > (1.0 + bb.config.behavior.switch_hysteresis) * current.score:
            log.debug(
                "switching from %s %d to %s %d", target.source, target.node_id, best.source, best.node_id
            )
            return self.stop_early(bb)
        return Status.RUNNING

    def arrived(self, bb: SearchBlackboard) -> None:
        bb.claim = None
        if bb.goal_node is not None:
            bb.world.add_to_blacklist(bb.goal_node.xy)

    def failed(self, bb: SearchBlackboard, why: str) -> None:
        bb.claim = None
        if bb.goal_node is not None:
            log.info(
                "navigation to %s %d failed (%s); blacklisted", bb.goal_node.source, bb.goal_node.node_id, why
            )
            bb.world.add_to_blacklist(bb.goal_node.xy)


class _SpinSequence(StatefulAction[SearchBlackboard]):
    """Runs a list of relative spins one after the other."""

    phase: Phase = "observing"

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self._steps: list[float] = []
        self._action_id: str | None = None
        self._failed = False

    def begin(self, bb: SearchBlackboard, steps: list[float]) -> Status:
        self._steps = list(steps)
        self._failed = False
        if not self._steps:
            return Status.SUCCESS
        bb.phase = self.phase
        self._next(bb)
        return Status.RUNNING

    def _next(self, bb: SearchBlackboard) -> None:
        angle = self._steps.pop(0)
        b = bb.config.behavior
        self._action_id = bb.actions.spin(angle, bb.now_s, b.spin_timeout_s, b.nav_spin_timeout_s)

    def on_running(self, bb: SearchBlackboard) -> Status:
        assert self._action_id is not None
        result = bb.actions.poll(self._action_id, bb.now_s)
        if result is None:
            return Status.RUNNING
        if result[0] != "succeeded":
            log.info("spin %s ended %s: %s", self._action_id, *result)
            self._failed = True
        if self._steps:
            self._next(bb)
            return Status.RUNNING
        return self.finished(bb, self._failed)

    def on_halted(self, bb: SearchBlackboard) -> None:
        if self._action_id is not None:
            bb.actions.cancel(self._action_id)
        self._steps = []

    def finished(self, bb: SearchBlackboard, any_failed: bool) -> Status:
        return Status.FAILURE if any_failed else Status.SUCCESS


class ObserveGraphNodes(_SpinSequence):
    """In-place spins toward the candidate nodes not yet observed (thesis: ObserveGraphNodes).

    Spins only after the base travelled ``spin_min_travel_m`` since the last observation. The spin
    covers the bearings of the unobserved candidates within the sight horizon and line of sight, and at
    least +-``observe_half_range_rad`` around the heading. With no candidate at all it turns a full
    circle instead, so that "nothing left" is only concluded after looking around. The value map does
    not decay meanwhile (lambda = 1.0 while observing). Observation is best effort: a failed spin does
    not fail the branch.
    """

    def on_start(self, bb: SearchBlackboard) -> Status:
        x, y, yaw = bb.robot_pose()
        b = bb.config.behavior
        last = bb.last_observation_xy
        if last is not None and math.hypot(x - last[0], y - last[1]) < b.spin_min_travel_m:
            return Status.SUCCESS
        if not bb.world.candidates:
            turns = split_spin(2.0 * math.pi, b.max_spin_step_rad)
        else:
            unobserved = bb.world.unobserved_in_sight()
            if not unobserved:
                return Status.SUCCESS
            bearings = np.array([math.atan2(n.xy[1] - y, n.xy[0] - x) for n in unobserved])
            relative = wrap_angle(bearings - yaw)
            lo = min(float(relative.min()), -b.observe_half_range_rad)
            hi = max(float(relative.max()), b.observe_half_range_rad)
            turns = split_spin(lo, b.max_spin_step_rad) + split_spin(hi - lo, b.max_spin_step_rad)
        bb.last_observation_xy = (x, y)
        status = self.begin(bb, turns)
        bb.observing = status is Status.RUNNING
        return status

    def finished(self, bb: SearchBlackboard, any_failed: bool) -> Status:
        bb.observing = False
        return Status.SUCCESS

    def on_halted(self, bb: SearchBlackboard) -> None:
        super().on_halted(bb)
        bb.observing = False


class RealignToObject(_SpinSequence):
    """Turn in place to face the detection (its latest position) before verifying it."""

    phase: Phase = "approaching"

    def on_start(self, bb: SearchBlackboard) -> Status:
        node = bb.target_node()
        if node is None:
            return Status.FAILURE
        x, y, yaw = bb.robot_pose()
        error = float(wrap_angle(math.atan2(node.xy[1] - y, node.xy[0] - x) - yaw))
        if abs(error) <= bb.config.behavior.realign_tolerance_rad:
            return Status.SUCCESS
        return self.begin(bb, split_spin(error, bb.config.behavior.max_spin_step_rad))

    def finished(self, bb: SearchBlackboard, any_failed: bool) -> Status:
        if any_failed:
            _reject_target(bb, "realignment spin failed")
        return super().finished(bb, any_failed)


class VerifyDetection(StatefulAction[SearchBlackboard]):
    """SUCCESS once a detection received after realignment, near the target, reaches the hard threshold.

    With ``detection.verification`` off it succeeds at once: single-stage confirmation, as in VLFM, where
    the first detection at the threshold is approached and declared on arrival.
    """

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self._since_s = 0.0

    def on_start(self, bb: SearchBlackboard) -> Status:
        if not bb.config.detection.verification:
            return Status.SUCCESS
        self._since_s = bb.now_s
        bb.phase = "verifying"
        return self.on_running(bb)

    def on_running(self, bb: SearchBlackboard) -> Status:
        node = bb.target_node()
        if node is None:
            return Status.FAILURE
        confirmed = bb.world.detections.confirmed_near(
            np.array(node.xy), self._since_s, bb.task.hard_threshold
        )
        if confirmed is not None:
            bb.target_track = confirmed.track_id
            return Status.SUCCESS
        if bb.now_s - self._since_s > bb.config.detection.verify_timeout_s:
            _reject_target(
                bb, f"no detection at the hard threshold {bb.task.hard_threshold:.2f} after realignment"
            )
            return Status.FAILURE
        return Status.RUNNING


# ------------------------------------------------------------------------------------------- the tree

"""The SAGE search tree (thesis section 3.6, appendix A) as data, and its leaves.

.. code-block:: text

    ReactiveSequence 'SAGE search'
      Condition 'within time limit'                       -> FAILURE ends the task: timeout
      Sequence 'single-object search'
        SyncAction 'publish prompt'
        WaitForInputs 'wait for map and pose'
        RepeatUntil 'until found or nothing left'          -> target confirmed / no node left
          ReactiveFallback 'detect or explore'
            Sequence 'confirm object'
              Condition 'fused detection sustained above soft threshold'
              ApproachPoseAdjustor 'approach pose at the object'
                GoToDetection 'go to detection'
              RealignToObject 'realign to object'
              VerifyDetection 'verify at hard threshold'
              SyncAction 'capture image'
              SyncAction 'mark found'
            Sequence 'explore'
              ObserveGraphNodes 'observe graph nodes'
              SyncAction 'select best exploration-memory node'
              ApproachPoseAdjustor 'reachable goal near the node'
                GoToExplorationNode 'go to exploration node'

The detection branch comes first in a reactive fallback, so a sustained detection preempts exploration
(the running exploration goal is cancelled). The per-task maps are cleared by ``start_task`` itself, so
that no input arriving between the start and the first tick is lost. Leaves are thin: the numbers come
from :class:`SearchWorld`, the commands go through :class:`ActionBook`.
"""

from __future__ import annotations

from .behavior_tree import (
    Condition,
    Node,
    ReactiveFallback,
    ReactiveSequence,
    RepeatUntil,
    Sequence,
    SyncAction,
)
from .search_blackboard import SearchBlackboard
from .search_leaves import (
    ApproachPoseAdjustor,
    GoToDetection,
    GoToExplorationNode,
    ObserveGraphNodes,
    RealignToObject,
    VerifyDetection,
    WaitForInputs,
    capture_image,
    detection_sustained,
    mark_found,
    publish_prompt,
    select_exploration_node,
    within_time_limit,
)


def build_search_tree() -> Node[SearchBlackboard]:
    """A fresh instance of the SAGE single-object search tree (module docstring)."""
    confirm = Sequence(
        "confirm object",
        [
            Condition("fused detection sustained above soft threshold", detection_sustained),
            ApproachPoseAdjustor(
                "approach pose at the object", GoToDetection("go to detection"), SearchBlackboard.target_node
            ),
            RealignToObject("realign to object"),
            VerifyDetection("verify at hard threshold"),
            SyncAction("capture image", capture_image),
            SyncAction("mark found", mark_found),
        ],
    )
    explore = Sequence(
        "explore",
        [
            ObserveGraphNodes("observe graph nodes"),
            SyncAction("select best exploration-memory node", select_exploration_node),
            ApproachPoseAdjustor(
                "reachable goal near the node",
                GoToExplorationNode("go to exploration node"),
                lambda bb: bb.explore_target,
            ),
        ],
    )
    return ReactiveSequence(
        "SAGE search",
        [
            Condition("within time limit", within_time_limit),
            Sequence(
                "single-object search",
                [
                    SyncAction("publish prompt", publish_prompt),
                    WaitForInputs("wait for map and pose"),
                    RepeatUntil(
                        "until found or nothing left",
                        ReactiveFallback("detect or explore", [confirm, explore]),
                        success_when=lambda bb: bb.found is not None,
                        failure_when=lambda bb: bb.exhausted,
                    ),
                ],
            ),
        ],
    )

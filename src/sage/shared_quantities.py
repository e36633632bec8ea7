"""Physical quantities that two services configure separately, and the check that they agree.

The simulator renders through a camera and drives a base; the coordinator casts its maps with that
camera's field of view and keeps goals clear of that base. Each service has to know the number, so it
lives in both configs (DESIGN.md rule 3 asks for one source): wherever a whole stack's configs are
known, they are checked here instead. :class:`~sage.stack.StackConfig` (synchronous runner, ``sage
eval``) checks on validation, ``sage up`` and ``sage demo`` (:func:`sage.launcher.start_stack`) before
they start a process. In both places the paths below are the same (``sim.camera.hfov_deg`` is the
camera of the stack's and of the sim service's config alike).

Not shared, although the names once suggested it: the relevance maps' 70 degree sector
(``coordinator.relevance.*.sector_fov_deg``, a parameter of the method) and the traversal costs (the
coordinator's goal-ranking ``costmap`` and the simulated navigator's ``navigation.path_cost_*`` are
different functions; docs/concepts.md, "Traversal cost").
"""

from __future__ import annotations

from dataclasses import dataclass
from operator import attrgetter

from sage.common.config import ConfigError
from sage.services.coordinator.config import CoordinatorConfig
from sage.services.sim.config import SimConfig


@dataclass(frozen=True)
class SharedQuantity:
    """One quantity: what it is, and its field in the simulator's and in the coordinator's config."""

    what: str
    sim_field: str
    coordinator_field: str


SHARED_QUANTITIES: tuple[SharedQuantity, ...] = (
    SharedQuantity("the camera's horizontal field of view", "camera.hfov_deg", "camera.hfov_deg"),
    SharedQuantity("the radius of the robot's base", "base.radius_m", "robot_radius_m"),
)


def check_shared_quantities(sim: SimConfig, coordinator: CoordinatorConfig) -> None:
    """Raise :class:`ConfigError` naming both fields and values of every quantity the two disagree on."""
    problems = []
    for quantity in SHARED_QUANTITIES:
        sim_value = attrgetter(quantity.sim_field)(sim)
        coordinator_value = attrgetter(quantity.coordinator_field)(coordinator)
        if sim_value != coordinator_value:
            problems.append(
                f"sim.{quantity.sim_field} is {sim_value} but coordinator.{quantity.coordinator_field} is "
                f"{coordinator_value}: both are {quantity.what}, set them to the same value"
            )
    if problems:
        raise ConfigError("; ".join(problems))

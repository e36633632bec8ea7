"""Coordinated search (docs/concepts.md, "Coordinated search"): the fleet's goal claims, pure data.

Each robot runs its own coordinator. Before it drives to a frontier or memory node it claims the node's
position, and it renews the claim every ``claim_period_s`` while it drives; the other coordinators keep
the claims they hear in a :class:`ClaimTable` and leave out of their candidates every node within
``claim_radius_m`` of another robot's live claim. A claim lives ``ttl_s`` (the sender's) after it was last
heard, on the receiver's clock, and goes at once when the sender releases it or its coordinator's
liveliness token disappears, so a robot that dies frees its goal within one time-to-live at worst. When
two robots claim the same place, the earlier claim (``since_s``, then the smaller robot id) keeps it: the
other robot sees its own goal excluded at its next review and chooses again.

Claims travel in the fleet's common frame; :class:`Alignment` maps this robot's map frame into it
(``map_from_robot``, identity by default: robots that share one SLAM map).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydantic import Field, model_validator

from sage.common.config import StrictModel
from sage.common.geometry.frames import planar_transform, rigid_inverse


class FleetConfig(StrictModel):
    """Coordinated search between the coordinators of several robots; off: a robot searches alone."""

    enabled: bool = Field(
        default=False,
        description="claim exploration goals on sage/<robot>/fleet/claim, skip other robots' claims and end "
        "a search another robot found (sage/<robot>/fleet/found); false: a robot searches alone, as before",
    )
    claim_radius_m: float = Field(
        default=1.5,
        gt=0.0,
        le=50.0,
        description="frontier and memory nodes this close to another robot's live claim are not chosen "
        "(our choice: about a frontier cluster's size, so neighbouring frontiers of one opening go too)",
    )
    claim_ttl_s: float = Field(
        default=3.0,
        gt=0.0,
        le=600.0,
        description="how long a receiver keeps a claim it has not heard renewed (sent with each claim)",
    )
    claim_period_s: float = Field(
        default=1.0,
        gt=0.0,
        le=60.0,
        description="a live claim is sent again this often (sim seconds); must be below claim_ttl_s",
    )
    frame_id: str = Field(
        default="fleet",
        min_length=1,
        max_length=64,
        description="name of the common frame claims and finds are exchanged in; others are refused",
    )
    map_from_robot: tuple[float, float, float] = Field(
        default=(0.0, 0.0, 0.0),
        description="x_m, y_m, yaw_deg of this robot's map frame in the common frame (identity: one shared "
        "map); the same triple as the memory's fleet.map_from_robot.<robot>",
    )

    @model_validator(mode="after")
    def _renewed_in_time(self) -> FleetConfig:
        if self.claim_period_s >= self.claim_ttl_s:
            raise ValueError(
                f"claim_period_s ({self.claim_period_s}) must be below claim_ttl_s ({self.claim_ttl_s}): "
                "a claim would expire before it is renewed"
            )
        if not all(math.isfinite(v) for v in self.map_from_robot):
            raise ValueError(f"map_from_robot must be finite, got {self.map_from_robot}")
        return self


class Alignment:
    """This robot's map frame in the fleet's common frame (:func:`planar_transform` of ``map_from_robot``,
    the memory's rule for the same triple)."""

    def __init__(self, x_m: float = 0.0, y_m: float = 0.0, yaw_deg: float = 0.0) -> None:
        self._common_from_map = planar_transform(x_m, y_m, yaw_deg)
        self._map_from_common = rigid_inverse(self._common_from_map)

    @classmethod
    def from_config(cls, config: FleetConfig) -> Alignment:
        return cls(*config.map_from_robot)

    def to_common(self, xyz: tuple[float, float, float]) -> tuple[float, float, float]:
        return _moved(self._common_from_map, xyz)

    def to_robot(self, xyz: tuple[float, float, float]) -> tuple[float, float, float]:
        return _moved(self._map_from_common, xyz)


def _moved(T: np.ndarray, xyz: tuple[float, float, float]) -> tuple[float, float, float]:
    x, y, z = T[:3, :3] @ np.asarray(xyz, dtype=np.float64) + T[:3, 3]
    return float(x), float(y), float(z)


@dataclass(frozen=True)
class Claim:
    """Another robot's live claim as this robot keeps it (position in the common frame)."""

    robot_id: str
    task_id: str
    position: tuple[float, float, float]
    since_s: float
    ttl_s: float
    heard_s: float
    """When this robot last heard it, on this robot's clock: the claim expires ``ttl_s`` later."""

    def live(self, now_s: float) -> bool:
        return now_s - self.heard_s <= self.ttl_s

    def precedes(self, robot_id: str, since_s: float) -> bool:
        """This claim keeps a contested place against ``robot_id``'s claim made at ``since_s``."""
        return (self.since_s, self.robot_id) < (since_s, robot_id)


class ClaimTable:
    """The other robots' claims as heard: expiry, liveliness loss, and the places they exclude."""

    def __init__(self, robot_id: str, claim_radius_m: float) -> None:
        self.robot_id = robot_id
        self.claim_radius_m = claim_radius_m
        self._claims: dict[str, Claim] = {}

    def hear(
        self,
        robot_id: str,
        task_id: str,
        position: tuple[float, float, float] | None,
        since_s: float,
        ttl_s: float,
        now_s: float,
    ) -> bool:
        """Keep (or, with ``position`` None, drop) ``robot_id``'s claim; False for this robot's own."""
        if robot_id == self.robot_id:
            return False
        if position is None:
            self._claims.pop(robot_id, None)
        else:
            self._claims[robot_id] = Claim(robot_id, task_id, position, since_s, ttl_s, now_s)
        return True

    def robot_gone(self, robot_id: str) -> None:
        """``robot_id``'s coordinator lost its liveliness: its claim goes at once."""
        self._claims.pop(robot_id, None)

    def live(self, now_s: float) -> list[Claim]:
        """The claims heard within their time-to-live; expired ones are forgotten."""
        self._claims = {r: c for r, c in self._claims.items() if c.live(now_s)}
        return sorted(self._claims.values(), key=lambda c: c.robot_id)

    def excluded(self, now_s: float, own: tuple[tuple[float, float, float], float] | None) -> np.ndarray:
        """(N, 2) common-frame places whose nodes this robot must not choose.

        ``own`` is this robot's current claim (position, since) if any: another claim within the radius
        of it excludes the place only if it came first (:meth:`Claim.precedes`), so exactly one of two
        robots that claimed one place at once gives way.
        """
        places = []
        for claim in self.live(now_s):
            if own is not None:
                (ox, oy, _), since_s = own
                contested = math.hypot(claim.position[0] - ox, claim.position[1] - oy) <= self.claim_radius_m
                if contested and not claim.precedes(self.robot_id, since_s):
                    continue
            places.append(claim.position[:2])
        return np.array(places, dtype=np.float64).reshape(-1, 2)


@dataclass(frozen=True)
class OutgoingClaim:
    """This robot's claim as it goes on the wire: position in the common frame, None to release."""

    task_id: str
    prompt: str
    position: tuple[float, float, float] | None
    source: str
    since_s: float
    ttl_s: float


@dataclass(frozen=True)
class FoundAnnouncement:
    """This robot confirmed its target: what goes on ``fleet/found`` (position in the common frame)."""

    task_id: str
    prompt: str
    position: tuple[float, float, float]


def same_query(prompt_a: str, prompt_b: str) -> bool:
    """Two searches look for the same thing: their target prompts match (case and outer spaces aside)."""
    return prompt_a.strip().casefold() == prompt_b.strip().casefold()


class FleetState:
    """One coordinator's side of coordinated search: the claims it heard and the claim it sends.

    The core calls :meth:`excluded_xy` every tick (places in this robot's map frame) and
    :meth:`outgoing` after it, which says what to send: a new claim at once (so the claim goes out
    before the goto that follows it), a renewal every ``claim_period_s``, and one release when the claim
    ends.
    """

    def __init__(self, robot_id: str, config: FleetConfig) -> None:
        self.config = config
        self.alignment = Alignment.from_config(config)
        self.table = ClaimTable(robot_id, config.claim_radius_m)
        self._held: tuple[tuple[float, float, float], float] | None = None
        """This robot's claim: common-frame position and since when."""
        self._sent_s: float | None = None
        self._released = True

    @property
    def enabled(self) -> bool:
        return self.config.enabled

    def excluded_xy(self, now_s: float) -> np.ndarray:
        """(N, 2) places in this robot's map frame that other robots' live claims keep."""
        common = self.table.excluded(now_s, self._held)
        return np.array(
            [self.alignment.to_robot((x, y, 0.0))[:2] for x, y in common], dtype=np.float64
        ).reshape(-1, 2)

    def outgoing(
        self, task_id: str, prompt: str, goal: tuple[float, float, float] | None, source: str, now_s: float
    ) -> OutgoingClaim | None:
        """What to send now for this robot's goal (own map frame; None: no goal), or None: nothing."""
        ttl = self.config.claim_ttl_s
        if goal is None:
            self._held = None
            if self._released:
                return None
            self._released = True
            return OutgoingClaim(task_id, prompt, None, source, now_s, ttl)
        position = self.alignment.to_common(goal)
        if self._held is None or self._held[0] != position:
            self._held, self._sent_s = (position, now_s), None
        due = self._sent_s is None or now_s - self._sent_s >= self.config.claim_period_s - 1e-9
        if not due:
            return None
        self._sent_s, self._released = now_s, False
        return OutgoingClaim(task_id, prompt, position, source, self._held[1], ttl)

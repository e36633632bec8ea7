"""Settings of the procedural home generator (:mod:`sage.scenes.generator`), with units in the names."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator


class GeneratorConfig(BaseModel):
    """Procedural homes (DESIGN.md 5.1): size, structure, and the checks every scene must pass."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

    min_rooms: int = Field(default=3, ge=3, le=12, description="fewest rooms, hallway included")
    max_rooms: int = Field(default=8, ge=3, le=12, description="most rooms, hallway included")
    min_area_m2: float = Field(default=40.0, description="smallest floor area", gt=10.0)
    max_area_m2: float = Field(default=200.0, description="largest floor area", gt=10.0, le=2000.0)
    wall_thickness_m: float = Field(default=0.1, description="wall thickness", gt=0.01, le=0.5)
    wall_height_m: float = Field(default=2.5, description="wall and ceiling height", gt=1.5, le=6.0)
    door_width_m: float = Field(default=0.9, description="width of door openings", gt=0.5, le=3.0)
    door_clearance_m: float = Field(
        default=0.9, description="kept free of furniture in front of doors", ge=0.0, le=3.0
    )
    hallway_width_range_m: tuple[float, float] = Field(
        default=(1.25, 1.6), description="hallway widths drawn from"
    )
    min_room_side_m: float = Field(default=2.2, description="shortest room side", gt=1.0, le=10.0)
    robot_radius_m: float = Field(
        default=0.18, description="base radius the home must admit", gt=0.01, le=2.0
    )
    passage_margin_m: float = Field(
        default=0.1,
        description="free space stays connected for a base this much wider per side",
        ge=0.0,
        le=1.0,
    )
    body_height_m: float = Field(
        default=1.0, description="geometry below this height is an obstacle", gt=0.1, le=3.0
    )
    reach_distance_m: float = Field(
        default=1.0, description="every object reachable this close", gt=0.0, le=10.0
    )
    grid_resolution_m: float = Field(
        default=0.05, description="cell size of the checks' grid", gt=0.005, le=0.5
    )
    max_layout_attempts: int = Field(default=100, ge=1, description="layouts drawn before giving up")
    placement_attempts: int = Field(default=12, ge=1, description="tries per object before it is left out")

    @model_validator(mode="after")
    def _ranges(self) -> GeneratorConfig:
        if self.min_rooms > self.max_rooms:
            raise ValueError(f"min_rooms {self.min_rooms} exceeds max_rooms {self.max_rooms}")
        if self.min_area_m2 > self.max_area_m2:
            raise ValueError(f"min_area_m2 {self.min_area_m2} exceeds max_area_m2 {self.max_area_m2}")
        lo, hi = self.hallway_width_range_m
        if not 0.0 < lo <= hi or lo < self.door_width_m + 0.3:
            raise ValueError(
                f"hallway_width_range_m {self.hallway_width_range_m} must be ordered and leave room for a "
                f"{self.door_width_m} m door at the hallway's end"
            )
        return self

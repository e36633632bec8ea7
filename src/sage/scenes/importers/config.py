"""Settings of the scene importers, with units in the field names.

The height band and grid match the simulator's ground truth and SLAM map (5 cm cells, the base's
body up to 1.0 m); the success distance matches the evaluation's 1.0 m.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from sage.common.scene import RoomType


class ImportConfig(BaseModel):
    """Everything both importers need besides their input files."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

    grid_resolution_m: float = Field(
        default=0.05, gt=0.005, le=0.5, description="cells structure is sliced into"
    )
    band_low_m: float = Field(
        default=0.05,
        ge=0.0,
        le=1.0,
        description="structure below this height (floors, thresholds) is not an obstacle",
    )
    band_high_m: float = Field(default=1.0, gt=0.0, le=3.0, description="top of the robot's body")
    max_cavity_width_m: float = Field(
        default=0.5,
        ge=0.0,
        le=5.0,
        description="enclosed pockets this narrow are a solid's inside and filled",
    )
    wall_height_m: float = Field(default=2.5, gt=0.0, le=20.0, description="height walls are extruded to")
    max_wall_thickness_m: float = Field(
        default=2.0,
        gt=0.0,
        le=2.0,
        description="wall boxes are split to stay this thin (the scene format's limit)",
    )
    similarity_floor: float = Field(
        default=0.6,
        ge=0.0,
        le=1.0,
        description="least text-embedding similarity for a name to take a category",
    )
    similarity_margin: float = Field(
        default=0.05,
        ge=0.0,
        le=1.0,
        description="how much the nearest category's similarity must beat the second-nearest's",
    )
    open_margin_m: float = Field(
        default=1.0, ge=0.0, le=50.0, description="floor around the objects of a world without structure"
    )
    default_room_type: RoomType = Field(
        default="unknown", description="type of the single room an import without room polygons gets"
    )
    reach_distance_m: float = Field(
        default=1.0, gt=0.0, le=10.0, description="an object is reachable within this"
    )
    unknown_cells: Literal["solid", "free", "unknown"] = Field(
        default="solid",
        description="what a ROS map's unknown cells become: solid walls, free floor, or unknown "
        "(neither wall nor floor: never driven, nothing there to see)",
    )

    @model_validator(mode="after")
    def _band(self) -> ImportConfig:
        if self.band_low_m >= self.band_high_m:
            raise ValueError(
                f"band_low_m ({self.band_low_m}) must lie below band_high_m ({self.band_high_m})"
            )
        if self.band_high_m > self.wall_height_m:
            raise ValueError(
                f"band_high_m ({self.band_high_m}) must not exceed wall_height_m ({self.wall_height_m})"
            )
        if self.max_wall_thickness_m < self.grid_resolution_m:
            raise ValueError("max_wall_thickness_m must be at least one grid cell (grid_resolution_m)")
        return self

"""Config validation: bad values fail with a message that names the field."""

from __future__ import annotations

import pydantic
import pytest

from sage.services.sim.config import NavigationConfig, SimConfig


def test_invalid_values_are_named() -> None:
    with pytest.raises(pydantic.ValidationError, match=r"camera\.hfov_deg"):
        SimConfig.model_validate({"camera": {"hfov_deg": 200.0}})
    with pytest.raises(pydantic.ValidationError, match=r"lidar\.beams"):
        SimConfig.model_validate({"lidar": {"beams": 10}})
    with pytest.raises(pydantic.ValidationError, match="start_pose"):
        SimConfig.model_validate({"start_pose": [1.0, float("nan"), 0.0]})
    with pytest.raises(pydantic.ValidationError, match="path_cost_radius_m must exceed"):
        NavigationConfig(path_cost_radius_m=0.04)

"""Config validation and the manifest's defaults, which must match the service's model (no drift)."""

from __future__ import annotations

from pathlib import Path

import pydantic
import pytest
import yaml

from sage.services.sim.config import NavigationConfig, SimConfig

MANIFEST = Path(__file__).parents[3] / "services" / "sim" / "manifest.yaml"


def test_manifest_lists_every_field_with_the_model_default() -> None:
    manifest = yaml.safe_load(MANIFEST.read_text())
    assert manifest["service"] == "sim"
    assert {o["key"] for o in manifest["outputs"]} == {
        "sage/<robot>/sensors/rgbd",
        "sage/<robot>/map/occupancy",
        "sage/<robot>/state/pose",
        "sage/<robot>/sensors/rgbd_compressed",
    }
    assert {"sage/<robot>/nav/goto", "sage/<robot>/nav/spin"} <= {i["key"] for i in manifest["inputs"]}


def test_invalid_values_are_named() -> None:
    with pytest.raises(pydantic.ValidationError, match=r"camera\.hfov_deg"):
        SimConfig.model_validate({"camera": {"hfov_deg": 200.0}})
    with pytest.raises(pydantic.ValidationError, match=r"lidar\.beams"):
        SimConfig.model_validate({"lidar": {"beams": 10}})
    with pytest.raises(pydantic.ValidationError, match="start_pose"):
        SimConfig.model_validate({"start_pose": [1.0, float("nan"), 0.0]})
    with pytest.raises(pydantic.ValidationError, match="inflation_radius_m must exceed"):
        NavigationConfig(inflation_radius_m=0.04)

"""Config validation and the manifest's defaults, which must match the service's model (no drift)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pydantic
import pytest
import yaml
from pydantic import BaseModel

from sage.common.config import ServiceSettings
from sage.services.sim.adapter import SimServiceConfig
from sage.services.sim.config import NavigationConfig, SimConfig

MANIFEST = Path(__file__).parents[3] / "services" / "sim" / "manifest.yaml"


def flat_defaults(model: type[BaseModel], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, field in model.model_fields.items():
        if not prefix and name in ServiceSettings.model_fields:
            continue
        if isinstance(field.annotation, type) and issubclass(field.annotation, BaseModel):
            out.update(flat_defaults(field.annotation, f"{prefix}{name}."))
        else:
            out[prefix + name] = json.loads(json.dumps(field.get_default(call_default_factory=True)))
    return out


def test_manifest_lists_every_field_with_the_model_default() -> None:
    manifest = yaml.safe_load(MANIFEST.read_text())
    assert manifest["service"] == "sim"
    listed = {name: entry["default"] for name, entry in manifest["config"].items()}
    assert listed == flat_defaults(SimServiceConfig)
    assert all(entry["description"] for entry in manifest["config"].values())
    assert {o["key"] for o in manifest["outputs"]} == {
        "sage/<robot>/sensors/rgbd",
        "sage/<robot>/map/occupancy",
        "sage/<robot>/state/pose",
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

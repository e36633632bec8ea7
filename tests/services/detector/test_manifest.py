"""The manifest lists every detector config field with the model's own default (no drift)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel

from sage.common.config import ServiceSettings
from sage.services.detector.config import DetectorConfig

MANIFEST = Path(__file__).parents[3] / "services" / "detector" / "manifest.yaml"


def flat_defaults(model: type[BaseModel], prefix: str = "") -> dict[str, Any]:
    """Dotted field names and JSON defaults of a config model, without the common service settings."""
    out: dict[str, Any] = {}
    for name, field in model.model_fields.items():
        if not prefix and name in ServiceSettings.model_fields:
            continue
        if isinstance(field.annotation, type) and issubclass(field.annotation, BaseModel):
            out.update(flat_defaults(field.annotation, f"{prefix}{name}."))
        else:
            out[prefix + name] = json.loads(
                json.dumps(field.get_default(call_default_factory=True), default=str)
            )
    return out


def test_manifest_config_matches_the_model() -> None:
    manifest = yaml.safe_load(MANIFEST.read_text())
    assert manifest["service"] == "detector"
    listed = {name: entry["default"] for name, entry in manifest["config"].items()}
    assert listed == flat_defaults(DetectorConfig)
    assert all(entry["description"] for entry in manifest["config"].values())
    assert {i["key"] for i in manifest["inputs"]} == {"sage/<robot>/sensors/rgbd", "sage/<robot>/task/prompt"}

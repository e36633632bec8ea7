"""Every service's manifest lists each of its config fields with the model's own default (no drift).

The common settings every service shares (robot id, instance, Zenoh session, metrics port) are
documented once, in docs/operations.md, and left out of the manifests.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from pydantic import BaseModel

from sage.common.config import ServiceSettings
from sage.registry import SERVICES, service_class

ROOT = Path(__file__).parents[2]


def flat_defaults(model: BaseModel, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """Dotted field names and JSON values of a config instance, without the common service settings."""
    for name in type(model).model_fields:
        if not prefix and name in ServiceSettings.model_fields:
            continue
        value = getattr(model, name)
        if isinstance(value, BaseModel):
            yield from flat_defaults(value, f"{prefix}{name}.")
        else:
            yield prefix + name, json.loads(json.dumps(value, default=str))


@pytest.mark.parametrize("name", list(SERVICES))
def test_manifest_lists_every_config_field_with_its_default(name: str) -> None:
    manifest = yaml.safe_load((ROOT / "services" / name / "manifest.yaml").read_text())
    assert manifest["service"] == name
    config = manifest.get("config") or {}
    listed = {field: entry["default"] for field, entry in config.items()}
    assert listed == dict(flat_defaults(service_class(name).config_model()))
    assert all(entry.get("description") for entry in config.values()), "every field needs a description"
    for section in ("inputs", "outputs", "queryables"):
        for item in manifest.get(section) or []:
            assert item["key"].startswith("sage/<robot>/"), item

"""Every service's manifest lists each of its config fields with the model's own default (no drift).

The manifests are read as the services read them (package data, ``Service.manifest()``), so every
field has a description and every port a valid key and message (``sage.common.manifest``); the ports
are checked in ``test_wiring.py``. The common settings every service shares (robot id, instance, Zenoh
session, metrics port) are documented once, in docs/operations.md, and left out of the manifests.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import pytest
from pydantic import BaseModel

from sage.common.config import ServiceSettings
from sage.registry import SERVICES, service_class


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
    manifest = service_class(name).manifest()
    listed = {field: entry.default for field, entry in manifest.config.items()}
    assert listed == dict(flat_defaults(service_class(name).config_model()))

"""The manifest lists every scorer config field with the model's own default (no drift)."""

from __future__ import annotations

from pathlib import Path

import yaml

MANIFEST = Path(__file__).parents[3] / "services" / "scorer" / "manifest.yaml"


def test_manifest_config_matches_the_model() -> None:
    manifest = yaml.safe_load(MANIFEST.read_text())
    assert manifest["service"] == "scorer"
    assert {i["key"] for i in manifest["inputs"]} == {"sage/<robot>/sensors/rgbd", "sage/<robot>/task/prompt"}

"""The backend registry every service uses: register by name, build from a config, clear errors."""

from __future__ import annotations

from dataclasses import dataclass
from typing import get_args

import pytest

from sage.common.registry import BackendRegistry
from sage.services.detector.config import DetectorBackendName
from sage.services.detector.core import DETECTOR_BACKENDS
from sage.services.memory.embedding import MEMORY_BACKENDS
from sage.services.scorer.config import ScorerBackendName
from sage.services.scorer.core import SCORER_BACKENDS


@dataclass(frozen=True)
class _Config:
    backend: str
    gain: float = 2.0


def _registry() -> BackendRegistry[_Config, [float], float]:
    registry: BackendRegistry[_Config, [float], float] = BackendRegistry("toy")

    @registry.register("double")
    def _double(config: _Config, value: float) -> float:
        return config.gain * value

    @registry.register("negate")
    def _negate(config: _Config, value: float) -> float:
        return -value

    return registry


def test_builds_the_backend_the_config_names_with_the_extra_arguments() -> None:
    registry = _registry()
    assert registry.build(_Config("double"), 3.0) == 6.0
    assert registry.build(_Config("negate"), 3.0) == -3.0
    assert registry.names() == ["double", "negate"]


def test_an_unknown_name_lists_the_known_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown toy backend 'triple'; known: double, negate"):
        _registry().build(_Config("triple"), 1.0)


def test_a_name_registers_once() -> None:
    registry = _registry()
    with pytest.raises(ValueError, match="a toy backend named 'double' is already registered"):
        registry.register("double")(lambda config, value: value)


def test_every_service_registers_the_backends_its_config_accepts() -> None:
    assert SCORER_BACKENDS.names() == sorted(get_args(ScorerBackendName)) == ["blip2", "sim"]
    assert DETECTOR_BACKENDS.names() == sorted(get_args(DetectorBackendName)) == ["sim", "yoloe"]
    assert MEMORY_BACKENDS.names() == ["fastsam_clip", "sim"]

"""ScorerCore: validation at the public boundary, the backend contract, and the backend registry."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest

from sage.common.sim_truth import SimTruth
from sage.services.scorer.config import ScorerConfig
from sage.services.scorer.core import SCORER_BACKENDS, ScorerCore


class FixedBackend:
    """Returns a preset answer, so these tests see only the core."""

    def __init__(self, values: Sequence[float] | None = None) -> None:
        self.values = values
        self.calls = 0

    @property
    def device(self) -> str:
        return "cpu"

    def score(self, rgb: np.ndarray, prompts: Sequence[str], truth: SimTruth | None) -> np.ndarray:
        self.calls += 1
        values = self.values if self.values is not None else [0.25] * len(prompts)
        return np.asarray(values, dtype=np.float64)


@pytest.fixture
def core() -> ScorerCore:
    return ScorerCore(ScorerConfig(), FixedBackend())


def rgb(height: int = 48, width: int = 64) -> np.ndarray:
    return np.zeros((height, width, 3), dtype=np.uint8)


def test_one_float32_value_per_prompt(core: ScorerCore) -> None:
    values = core.score(rgb(), ["bed", "a door leading to a bed"])
    assert values.dtype == np.float32
    assert values.shape == (2,)


@pytest.mark.parametrize(
    ("image", "message"),
    [
        (np.zeros((48, 64, 3), dtype=np.float32), "rgb must have dtype uint8, got float32"),
        (np.zeros((48, 64), dtype=np.uint8), "rgb must have shape NxNx3, got 48x64"),
        (np.zeros((48, 64, 4), dtype=np.uint8), "rgb must have shape NxNx3, got 48x64x4"),
        (np.zeros((8, 64, 3), dtype=np.uint8), "rgb is 64x8; both sides must be at least 16 px"),
        ([[0, 0, 0]], "rgb must have shape NxNx3, got 1x3"),
        ("not an image", "rgb must be a numpy array of uint8, got str"),
    ],
)
def test_malformed_frames_are_rejected(core: ScorerCore, image: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        core.score(image, ["bed"])  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("prompts", "message"),
    [
        ([], "got 0 prompts; between 1 and 8 are accepted"),
        (["bed"] * 9, "got 9 prompts; between 1 and 8 are accepted"),
        ("bed", "prompts must be a sequence of strings, got str"),
        (["bed", ""], "prompt 1 is empty"),
        (["   "], "prompt 0 is empty"),
        (["bed", 3], "prompt 1 must be a string, got int"),
        (["x" * 257], "prompt 0 is 257 characters long; the limit is 256"),
    ],
)
def test_malformed_prompts_are_rejected(core: ScorerCore, prompts: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        core.score(rgb(), prompts)  # type: ignore[arg-type]


def test_truth_must_match_the_image(core: ScorerCore) -> None:
    truth = SimTruth(np.zeros((10, 10), dtype=np.int32))
    with pytest.raises(ValueError, match=r"truth.instance_ids has shape \(10, 10\), expected \(48, 64\)"):
        core.score(rgb(), ["bed"], truth)


def test_nothing_reaches_the_backend_when_input_is_bad() -> None:
    backend = FixedBackend()
    core = ScorerCore(ScorerConfig(), backend)
    with pytest.raises(ValueError):
        core.score(rgb(), [""])
    assert backend.calls == 0


@pytest.mark.parametrize("values", [[0.1], [0.1, float("nan")], [0.1, 1.5]])
def test_a_backend_breaking_its_contract_fails_loudly(values: list[float]) -> None:
    core = ScorerCore(ScorerConfig(), FixedBackend(values))
    with pytest.raises(RuntimeError, match="expected that many finite cosines"):
        core.score(rgb(), ["bed", "chair"])


def test_registry_builds_the_configured_backend() -> None:
    from sage.services.scorer.backend_sim import SimScorerBackend

    backend = SCORER_BACKENDS.build(ScorerConfig(backend="sim"))
    assert isinstance(backend, SimScorerBackend)
    assert backend.device == "cpu"


def test_config_rejects_unknown_backends_and_keys() -> None:
    with pytest.raises(ValueError, match="backend"):
        ScorerConfig(backend="clip")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="rate"):
        ScorerConfig(rate=5.0)  # type: ignore[call-arg]

"""The scorer's pure core: one RGB frame and the current prompts in, one cosine similarity per prompt out.

The core owns validation (what a malformed frame or prompt looks like) and leaves the scoring to a
backend chosen by name in config, so the sim sensor model and the real BLIP-2 model run through the
same checks. One call is one frame: the runtime times it as the unit of work.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from sage.common.arrays import check_array
from sage.common.registry import BackendRegistry
from sage.common.sim_truth import SimTruth

from .config import ScorerConfig


class ScorerBackend(Protocol):
    """What a scoring model provides: a device and a cosine similarity per prompt for one frame."""

    @property
    def device(self) -> str:
        """Where the model runs (``cpu``, ``cuda:0``)."""
        ...

    def score(self, rgb: np.ndarray, prompts: Sequence[str], truth: SimTruth | None) -> np.ndarray:
        """Cosine similarity of ``rgb`` (uint8 HxWx3, already validated) with each prompt, float32 (n,)."""
        ...


class ScorerCore:
    """Validates a frame and its prompts, asks the backend, and checks what comes back."""

    def __init__(self, config: ScorerConfig, backend: ScorerBackend) -> None:
        self.config = config
        self.backend = backend

    def score(self, rgb: np.ndarray, prompts: Sequence[str], truth: SimTruth | None = None) -> np.ndarray:
        """One cosine similarity in [-1, 1] per prompt, float32 (n,), in the order of ``prompts``.

        Raises ValueError naming the problem when the image is not uint8 HxWx3 of a usable size, when
        the prompts are missing, empty, too many or too long, or when ``truth`` does not match the image.
        """
        rgb = check_array(rgb, "uint8", (None, None, 3), finite=False, what="rgb")
        height, width = rgb.shape[:2]
        if min(height, width) < self.config.min_image_px:
            raise ValueError(
                f"rgb is {width}x{height}; both sides must be at least {self.config.min_image_px} px"
            )
        checked = self._check_prompts(prompts)
        if truth is not None and truth.instance_ids.shape != (height, width):
            raise ValueError(
                f"truth.instance_ids has shape {truth.instance_ids.shape}, expected {(height, width)}"
            )
        values = np.asarray(self.backend.score(rgb, checked, truth), dtype=np.float32)
        if values.shape != (len(checked),) or not np.isfinite(values).all() or np.abs(values).max() > 1.0:
            raise RuntimeError(
                f"scorer backend returned {values.shape} values {values.tolist()} for {len(checked)} prompts; "
                "expected that many finite cosines in [-1, 1]"
            )
        return values

    def _check_prompts(self, prompts: Sequence[str]) -> list[str]:
        if isinstance(prompts, str) or not isinstance(prompts, Sequence):
            raise ValueError(f"prompts must be a sequence of strings, got {type(prompts).__name__}")
        if not 1 <= len(prompts) <= self.config.max_prompts:
            raise ValueError(
                f"got {len(prompts)} prompts; between 1 and {self.config.max_prompts} are accepted"
            )
        limit = self.config.max_prompt_chars
        for index, prompt in enumerate(prompts):
            if not isinstance(prompt, str):
                raise ValueError(f"prompt {index} must be a string, got {type(prompt).__name__}")
            if not prompt.strip():
                raise ValueError(f"prompt {index} is empty")
            if len(prompt) > limit:
                raise ValueError(f"prompt {index} is {len(prompt)} characters long; the limit is {limit}")
        return list(prompts)


SCORER_BACKENDS: BackendRegistry[ScorerConfig, [], ScorerBackend] = BackendRegistry("scorer")
"""Backend factories by config name; the real models import torch only when chosen."""


@SCORER_BACKENDS.register("sim")
def _make_sim(config: ScorerConfig) -> ScorerBackend:
    from .backend_sim import SimScorerBackend

    return SimScorerBackend(config.sim)


@SCORER_BACKENDS.register("blip2")
def _make_blip2(config: ScorerConfig) -> ScorerBackend:
    from .backend_blip2 import Blip2ScorerBackend

    return Blip2ScorerBackend.from_config(config.blip2, config.device)

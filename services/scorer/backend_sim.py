"""The sim scorer: a sensor model of BLIP-2 image-text similarity built on the simulator's ground truth.

Without vision-language weights, the frame's "image embedding" is mixed from what the camera sees: the
text embeddings of the visible instances' categories, weighted by how much of a centre-weighted pixel
budget each covers (BLIP-2, like any captioning-trained model, is dominated by large central content),
plus the room type the view shows as context (a bedroom makes "bed" plausible before any bed is seen),
plus Gaussian noise. The room context comes only from what is in view: ``SimTruth.room_type`` is the
room most of the view's surface lies in, so a camera in a hallway looking into a bedroom gets
"bedroom", and one facing the hallway wall gets "hallway". Its cosine with the prompt embedding is then mapped to BLIP-2's narrow ITC range. This is a
model for testing the method, not a claim about BLIP-2 (DESIGN.md section 5.3).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

import numpy as np

from sage.common.sim_truth import SimTruth
from sage.common.text_encoder import EMBEDDING_DIM, TextEncoder, shared_text_encoder

from .config import SimScorerConfig


def centre_weights(height: int, width: int, sigma: float) -> np.ndarray:
    """Gaussian weight of each pixel's distance to the image centre.

    Distances are in normalised image coordinates (both sides span 1) divided by the half diagonal, so
    ``sigma`` means the same at any resolution and aspect ratio.
    """
    v = (np.arange(height) + 0.5 - height / 2.0) / height
    u = (np.arange(width) + 0.5 - width / 2.0) / width
    half_diagonal = 0.5 * np.hypot(1.0, 1.0)
    r2 = (u[None, :] ** 2 + v[:, None] ** 2) / half_diagonal**2
    return np.exp(-0.5 * r2 / sigma**2)


def instance_weights(
    instance_ids: np.ndarray, weights: np.ndarray, total: float | None = None
) -> dict[int, float]:
    """Each visible instance's share of the total pixel weight (shares of all instances sum to <= 1).

    ``total`` is ``weights.sum()`` if the caller has it (the scorer keeps it with its weights).
    """
    total = float(weights.sum()) if total is None else total
    ids = instance_ids.ravel()
    mask = ids > 0
    sums = np.bincount(ids[mask], weights=weights.ravel()[mask])
    present = np.flatnonzero(sums)
    return {int(i): float(sums[i] / total) for i in present}


class SimScorerBackend:
    """Scores a frame from its instance-id image, category map and room type (see module docstring)."""

    def __init__(self, params: SimScorerConfig, encoder: TextEncoder | None = None) -> None:
        self.params = params
        self._encoder = encoder if encoder is not None else shared_text_encoder()
        self._weights_cache: dict[tuple[int, int], tuple[np.ndarray, float]] = {}

    @property
    def device(self) -> str:
        return "cpu"

    def image_embedding(self, truth: SimTruth, noise: np.ndarray) -> np.ndarray:
        """The unit-norm mixed embedding of a frame; ``noise`` is a standard normal 384-vector.

        Pixels of no labelled instance (walls, floor, unlabelled clutter) count as ``background_text``,
        so an empty view is as unremarkable to the scorer as a blank wall is to BLIP-2. Shares enter
        as ``share ** share_exponent``: an exponent below 1 lets a small object in view move the
        embedding more than its pixel count alone would, as it moves a captioning model's attention.
        """
        height, width = truth.instance_ids.shape
        key = (height, width)
        if key not in self._weights_cache:
            pixel_weights = centre_weights(height, width, self.params.centre_sigma_fraction_of_half_diagonal)
            self._weights_cache[key] = pixel_weights, float(pixel_weights.sum())
        shares = instance_weights(truth.instance_ids, *self._weights_cache[key])
        labelled = {i: w for i, w in shares.items() if i in truth.categories}
        texts = [truth.categories[i] for i in labelled] + [self.params.background_text]
        shares_out = [*labelled.values(), max(0.0, 1.0 - sum(labelled.values()))]
        weights = [share**self.params.share_exponent for share in shares_out]
        if truth.room_type:
            texts.append(truth.room_type)
            weights.append(self.params.room_weight)
        mix = np.asarray(weights, dtype=np.float32) @ self._encoder.encode(texts)
        mix = mix + self.params.noise_std * noise / np.sqrt(noise.size)
        return (mix / np.linalg.norm(mix)).astype(np.float32)

    def score(self, rgb: np.ndarray, prompts: Sequence[str], truth: SimTruth | None) -> np.ndarray:
        """Mapped cosine of the frame's mixed embedding with each prompt; the noise depends on the frame.

        The noise stream is seeded by ``(seed, hash of the RGB bytes)``: the same frame always gets the
        same value (a network is deterministic), and dropping frames does not shift later noise.
        """
        if truth is None:
            raise ValueError(
                "the sim scorer backend needs the simulator's ground truth (SimTruth) with every frame; "
                "frames from a real camera need backend blip2"
            )
        digest = hashlib.blake2b(rgb.tobytes(), digest_size=8).digest()
        rng = np.random.default_rng([self.params.seed, int.from_bytes(digest, "little")])
        embedding = self.image_embedding(truth, rng.standard_normal(EMBEDDING_DIM))
        cosine = self._encoder.encode(list(prompts)) @ embedding
        mapped = self.params.similarity_offset + self.params.similarity_gain * cosine
        return np.clip(mapped, -1.0, 1.0).astype(np.float32)

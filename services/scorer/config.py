"""Configuration of the scorer service: which backend, how often, and each backend's parameters.

The scorer turns the newest RGB frame and the current prompts into one image-text cosine similarity
per prompt (thesis section 3.2, the value map's input). Two backends sit behind a registry chosen by
``backend``: ``blip2`` (the real BLIP-2 image-text contrastive head) and ``sim`` (a sensor model that
reads the simulator's ground truth, DESIGN.md section 5.3).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field

from sage.common.config import ServiceSettings, StrictModel
from sage.common.schemas import MAX_PROMPT_CHARS

ScorerBackendName = Literal["sim", "blip2"]
DeviceName = Literal["cpu", "cuda"]


class Blip2Config(StrictModel):
    """Where the BLIP-2 retrieval weights come from and how they run."""

    model_path: Path | None = Field(
        default=None,
        description="folder with a saved Blip2ForImageTextRetrieval and its processor; "
        "empty means the Hugging Face cache entry of hf_model_id",
    )
    hf_model_id: str = Field(
        default="Salesforce/blip2-itm-vit-g",
        min_length=1,
        description="Hugging Face model id looked up in the local cache (never downloaded at run time)",
    )
    dtype: Literal["auto", "float32", "float16", "bfloat16"] = Field(
        default="auto", description="weights dtype; auto is float16 on CUDA and float32 on the CPU"
    )
    max_text_tokens: int = Field(
        default=35, ge=4, le=512, description="text token budget; LAVIS truncates ITC text at 35 tokens"
    )


class SimScorerConfig(StrictModel):
    """The sim scorer's sensor model (docs/perception.md explains each term).

    The image embedding is ``sum_i w_i e(category_i) + w_bg e(background_text) + room_weight e(room)
    + noise_std n`` with ``w_i = share_i ** share_exponent``, ``share_i`` the instance's share of a
    centre-weighted pixel budget and ``w_bg`` the same for the rest of the image; its cosine ``c`` with the prompt maps to the reported value ``similarity_offset +
    similarity_gain * c``, which puts values in BLIP-2's narrow ITC range (about 0.1 to 0.5).
    """

    seed: int = Field(default=0, ge=0, description="noise seed; the frame's content picks the stream")
    centre_sigma_fraction_of_half_diagonal: float = Field(
        default=0.5,
        gt=0.0,
        le=10.0,
        description="width of the centre weighting, as a fraction of the half image diagonal",
    )
    share_exponent: float = Field(
        default=0.5, gt=0.0, le=2.0, description="pixel shares enter the mix raised to this power"
    )
    background_text: str = Field(
        default="walls and floor", min_length=1, description="what pixels of no labelled instance show"
    )
    room_weight: float = Field(
        default=0.25, ge=0.0, le=5.0, description="weight of the embedding of the room type in view"
    )
    noise_std: float = Field(default=0.6, ge=0.0, le=5.0, description="norm scale of the Gaussian noise")
    similarity_offset: float = Field(default=-0.05, ge=-1.0, le=1.0, description="reported value at cosine 0")
    similarity_gain: float = Field(default=0.6, gt=0.0, le=2.0, description="reported value per unit cosine")


class ScorerConfig(ServiceSettings):
    """The scorer service: backend choice, loop rate, input limits and backend parameters."""

    backend: ScorerBackendName = Field(default="sim", description="sim (sensor model) or blip2 (real model)")
    rate_hz: float = Field(default=10.0, gt=0.0, le=1000.0, description="scoring loop rate")
    device: DeviceName = Field(
        default="cpu", description="cuda runs the model on the GPU when one is present"
    )
    max_prompts: int = Field(default=8, ge=1, le=8, description="prompts scored per frame at most")
    max_prompt_chars: int = Field(
        default=MAX_PROMPT_CHARS, ge=1, le=MAX_PROMPT_CHARS, description="longest accepted prompt"
    )
    min_image_px: int = Field(default=16, ge=1, description="smallest accepted image side")
    blip2: Blip2Config = Field(default_factory=Blip2Config)
    sim: SimScorerConfig = Field(default_factory=SimScorerConfig)

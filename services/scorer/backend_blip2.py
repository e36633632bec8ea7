"""The real scorer: BLIP-2's image-text contrastive (ITC) similarity, as the thesis computes it via LAVIS.

The Q-Former turns the image into ``num_query_tokens`` embeddings; the prompt's [CLS] embedding is
compared with each (cosine, after the two projections) and the maximum over query tokens is the
frame's similarity. That is ``Blip2ForImageTextRetrieval(..., use_image_text_matching_head=False)``;
this backend runs the same modules in two halves so that the text half is computed once per prompt
rather than once per frame (prompts change per query, frames arrive at 10 Hz). A test checks that the
halves give the same numbers as the model's own forward.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch.nn import functional

from sage.common.model_files import MissingModelError, hf_download_hint
from sage.common.sim_truth import SimTruth
from sage.common.torch_device import resolve_device

from .config import Blip2Config

log = logging.getLogger(__name__)

_TEXT_CACHE_SIZE = 64


def _weights_dtype(name: str, device: torch.device) -> torch.dtype:
    if name == "auto":
        return torch.float16 if device.type == "cuda" else torch.float32
    return {"float32": torch.float32, "float16": torch.float16, "bfloat16": torch.bfloat16}[name]


def _missing_weights_message(config: Blip2Config, source: str, reason: str) -> str:
    return (
        f"scorer backend blip2: BLIP-2 retrieval weights could not be loaded from {source} ({reason}); "
        f"{hf_download_hint(config.hf_model_id)}, or save the model and its processor with "
        "save_pretrained(DIR) and set scorer.blip2.model_path to DIR; without weights, use scorer backend sim"
    )


class Blip2ScorerBackend:
    """BLIP-2 ITC cosine similarity of a frame with each prompt (max over Q-Former query tokens)."""

    def __init__(self, model: Any, image_processor: Any, tokenizer: Any, max_text_tokens: int) -> None:
        """Wrap a loaded ``Blip2ForImageTextRetrieval``, its image processor and its tokenizer."""
        self._model = model.eval()
        self._image_processor = image_processor
        self._tokenizer = tokenizer
        self._max_text_tokens = max_text_tokens
        self._text_cache: dict[str, torch.Tensor] = {}

    @classmethod
    def from_config(cls, config: Blip2Config, device: str) -> Blip2ScorerBackend:
        """Load weights and processor from ``model_path`` or the local Hugging Face cache, never the network.

        Raises MissingModelError (one line) saying how to provide the weights when they are not there.
        """
        from transformers import AutoProcessor, Blip2ForImageTextRetrieval

        torch_device = resolve_device(device)
        if config.model_path is not None:
            source = str(config.model_path)
            if not config.model_path.is_dir():
                raise MissingModelError(_missing_weights_message(config, source, "no such folder"))
        else:
            source = config.hf_model_id
        try:
            processor = AutoProcessor.from_pretrained(source, local_files_only=True)
            model: Any = Blip2ForImageTextRetrieval.from_pretrained(
                source, local_files_only=True, dtype=_weights_dtype(config.dtype, torch_device)
            )
        except OSError as exc:
            raise MissingModelError(
                _missing_weights_message(config, source, str(exc).splitlines()[0])
            ) from exc
        log.info("loaded BLIP-2 retrieval model from %s on %s", source, torch_device)
        return cls(
            model.to(torch_device), processor.image_processor, processor.tokenizer, config.max_text_tokens
        )

    @property
    def device(self) -> str:
        return str(next(self._model.parameters()).device)

    @torch.inference_mode()
    def image_features(self, rgb: np.ndarray) -> torch.Tensor:
        """Unit-norm projected Q-Former query embeddings of one image, (num_query_tokens, D)."""
        model = self._model
        pixels = self._image_processor(images=rgb, input_data_format="channels_last", return_tensors="pt")
        pixel_values = pixels["pixel_values"].to(self.device, model.vision_model.dtype)
        image_embeds = model.vision_model(pixel_values=pixel_values).last_hidden_state
        image_mask = torch.ones(image_embeds.shape[:-1], dtype=torch.long, device=image_embeds.device)
        queries = model.qformer(
            query_embeds=model.query_tokens.expand(image_embeds.shape[0], -1, -1),
            encoder_hidden_states=image_embeds,
            encoder_attention_mask=image_mask,
        ).last_hidden_state
        queries = queries.to(dtype=model.vision_projection.weight.dtype)
        return functional.normalize(model.vision_projection(queries), dim=-1)[0]

    @torch.inference_mode()
    def text_features(self, prompts: Sequence[str]) -> torch.Tensor:
        """Unit-norm projected [CLS] embeddings of the prompts, (n, D); each prompt is encoded once."""
        missing = [p for p in dict.fromkeys(prompts) if p not in self._text_cache]
        if missing:
            model = self._model
            tokens = self._tokenizer(
                missing, padding=True, truncation=True, max_length=self._max_text_tokens, return_tensors="pt"
            ).to(self.device)
            text = model.qformer(
                query_embeds=model.embeddings(input_ids=tokens["input_ids"]),
                query_length=0,
                attention_mask=tokens["attention_mask"],
            ).last_hidden_state
            text = text.to(dtype=model.text_projection.weight.dtype)
            features = functional.normalize(model.text_projection(text[:, 0, :]), dim=-1)
            if len(self._text_cache) + len(missing) > _TEXT_CACHE_SIZE:
                self._text_cache = {p: f for p, f in self._text_cache.items() if p in prompts}
            self._text_cache.update(zip(missing, features, strict=True))
        return torch.stack([self._text_cache[p] for p in prompts])

    @torch.inference_mode()
    def score(self, rgb: np.ndarray, prompts: Sequence[str], truth: SimTruth | None) -> np.ndarray:
        """ITC similarity per prompt: max over query tokens of the cosine (thesis section 3.2, LAVIS)."""
        similarity = self.image_features(rgb) @ self.text_features(prompts).T
        return similarity.max(dim=0).values.float().cpu().numpy()

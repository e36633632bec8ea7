"""The BLIP-2 backend on a tiny randomly initialised Blip2ForImageTextRetrieval built offline.

The model, its BlipImageProcessor and a BertTokenizer over a vocab written here are saved with
save_pretrained and loaded back through the backend's own loader, so the whole real code path runs.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
import torch

from sage.bench.perception import random_blip2
from sage.common.exit_codes import ExitCode
from sage.common.model_files import MissingModelError
from sage.services.scorer.backend_blip2 import Blip2ScorerBackend
from sage.services.scorer.config import Blip2Config, ScorerConfig
from sage.services.scorer.core import SCORER_BACKENDS, ScorerCore

pytestmark = pytest.mark.slow  # imports transformers and builds a model: about 5 s

PROMPTS = ["a bed", "a door leading to a bed", "the chair"]


@pytest.fixture(scope="module")
def saved_model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from transformers import Blip2Processor

    torch.manual_seed(0)
    folder = tmp_path_factory.mktemp("blip2")
    model, image_processor, tokenizer = random_blip2(folder, "tiny")
    model.save_pretrained(folder)
    Blip2Processor(image_processor=image_processor, tokenizer=tokenizer).save_pretrained(folder)
    return folder


@pytest.fixture(scope="module")
def core(saved_model: Path) -> ScorerCore:
    config = ScorerConfig(backend="blip2", blip2=Blip2Config(model_path=saved_model))
    return ScorerCore(config, SCORER_BACKENDS.build(config))


def frame(seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, size=(240, 320, 3), dtype=np.uint8)


def test_scores_have_one_cosine_per_prompt(core: ScorerCore) -> None:
    values = core.score(frame(), PROMPTS)
    assert values.dtype == np.float32
    assert values.shape == (3,)
    assert np.all(np.abs(values) <= 1.0)
    assert core.backend.device == "cpu"


def test_scores_equal_the_models_own_itc_forward(core: ScorerCore) -> None:
    """The split image/text halves are the ITC head of Blip2ForImageTextRetrieval, max over queries."""
    backend = core.backend
    assert isinstance(backend, Blip2ScorerBackend)
    rgb = frame(3)
    ours = core.score(rgb, PROMPTS)
    pixels = backend._image_processor(images=rgb, input_data_format="channels_last", return_tensors="pt")
    tokens = backend._tokenizer(PROMPTS, padding=True, truncation=True, max_length=35, return_tensors="pt")
    with torch.inference_mode():
        reference = backend._model(
            pixel_values=pixels["pixel_values"],
            input_ids=tokens["input_ids"],
            attention_mask=tokens["attention_mask"],
            use_image_text_matching_head=False,
        ).logits_per_image
    np.testing.assert_allclose(ours, reference[0].numpy(), atol=1e-5)


def test_different_images_give_different_scores_and_text_is_cached(core: ScorerCore) -> None:
    backend = core.backend
    assert isinstance(backend, Blip2ScorerBackend)
    a = core.score(frame(1), PROMPTS)
    cached = dict(backend._text_cache)
    b = core.score(frame(2), PROMPTS)
    assert not np.allclose(a, b)
    assert all(backend._text_cache[p] is cached[p] for p in PROMPTS)


def test_prompt_order_is_kept(core: ScorerCore) -> None:
    rgb = frame(4)
    forward = core.score(rgb, PROMPTS)
    backward = core.score(rgb, PROMPTS[::-1])
    np.testing.assert_allclose(forward, backward[::-1], atol=1e-6)


def test_missing_model_folder_says_how_to_provide_weights(tmp_path: Path) -> None:
    config = ScorerConfig(backend="blip2", blip2=Blip2Config(model_path=tmp_path / "absent"))
    with pytest.raises(
        MissingModelError, match=r"no such folder.*`hf download Salesforce/blip2-itm-vit-g`"
    ) as caught:
        SCORER_BACKENDS.build(config)
    assert "\n" not in str(caught.value)
    assert caught.value.exit_code == ExitCode.MISSING_MODEL


def test_empty_hugging_face_cache_says_how_to_provide_weights(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path))
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    config = ScorerConfig(backend="blip2", blip2=Blip2Config(hf_model_id="Salesforce/blip2-itm-vit-g"))
    with pytest.raises(MissingModelError, match=r"set scorer\.blip2\.model_path"):
        SCORER_BACKENDS.build(config)


def test_cuda_request_without_a_gpu_falls_back_to_the_cpu(
    saved_model: Path, caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with caplog.at_level(logging.WARNING):
        backend = Blip2ScorerBackend.from_config(Blip2Config(model_path=saved_model), "cuda")
    assert backend.device == "cpu"
    assert "no CUDA device" in caplog.text

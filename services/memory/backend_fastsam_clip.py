"""The real memory embedding backend: FastSAM segments from RGB alone, one CLIP embedding per masked crop.

OpenFusion runs SEEM, one network that segments a keyframe and embeds every segment in the space of
its own text encoder. This backend gets the same output from two open models: FastSAM (a
class-agnostic YOLOv8-seg "segment everything" model in ultralytics) proposes masks without any
prompt, and a CLIP-family image-text model (transformers ``CLIPModel`` or ``SiglipModel``) embeds
each segment from its masked crop: the segment's bounding box, pixels outside the mask set to the
model's mean colour, padded to a square so the processor's centre crop keeps the whole segment.
Prompts are embedded by the same model's text tower (:class:`ClipTextTower`), so memory queries and
segments share one space. Unlike SEEM, whose mask embeddings see the whole image through its decoder,
a crop embedding sees only the segment, so context ("the chair by the window") is lost, and FastSAM's
masks come from one pass of a detector rather than SEEM's panoptic decoder.

Neither depth nor the simulator's truth is used: this backend works on a robot or a recorded bag, and
:class:`~sage.services.memory.core.MemoryCore` never hands it the truth (``reads_truth`` is False).
Weights come from local paths or the Hugging Face cache (``from_config``); missing ones raise
:class:`~sage.common.model_files.MissingModelError` with the command that fetches them.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.nn import functional

from sage.common.model_files import (
    FASTSAM_WEIGHTS,
    MissingModelError,
    hf_download_hint,
    ultralytics_download_hint,
)
from sage.common.sim_truth import SimTruth
from sage.common.torch_device import resolve_device
from sage.services.memory.config import FastsamClipConfig
from sage.services.memory.embedding import SegmentSet

log = logging.getLogger(__name__)

_MIN_CONFIDENCE = 1e-3  # SegmentSet confidences lie in (0, 1]; random weights give tiny scores


def _features(output: Any) -> torch.Tensor:
    """``get_*_features`` return a tensor, or in some transformers versions an output with a pooler."""
    return output if isinstance(output, torch.Tensor) else output.pooler_output


class ClipTextTower:
    """Prompts embedded by the CLIP-family model's text tower: the memory's query space with this backend."""

    def __init__(self, model: Any, tokenizer: Any, device: torch.device) -> None:
        self._model = model
        self._tokenizer = tokenizer
        self._device = device
        self._max_tokens = int(model.config.text_config.max_position_embeddings)
        self._padding: bool | str = "max_length" if model.config.model_type == "siglip" else True

    @torch.inference_mode()
    def encode(self, texts: Sequence[str]) -> np.ndarray:
        """Unit-norm text embeddings (n, D) float32."""
        tokens = self._tokenizer(
            list(texts),
            padding=self._padding,
            truncation=True,
            max_length=self._max_tokens,
            return_tensors="pt",
        ).to(self._device)
        features = _features(self._model.get_text_features(**tokens))
        return functional.normalize(features.float(), dim=-1).cpu().numpy()


class FastsamClipBackend:
    """Class-agnostic FastSAM masks, each embedded by CLIP from its masked crop (see module docstring)."""

    reads_truth = False

    def __init__(
        self, segmenter: Any, clip: Any, tokenizer: Any, image_processor: Any, config: FastsamClipConfig
    ) -> None:
        """Wrap a loaded ``ultralytics.FastSAM``, a CLIP-family model with its tokenizer and image processor."""
        self._segmenter = segmenter
        self._clip = clip.eval()
        self._image_processor = image_processor
        self._config = config
        self._device = next(clip.parameters()).device
        self.text_encoder = ClipTextTower(self._clip, tokenizer, self._device)
        self.embedding_dim = int(self.text_encoder.encode(["object"]).shape[1])
        mean = getattr(image_processor, "image_mean", None) or [0.5, 0.5, 0.5]
        self._fill = np.clip(np.rint(np.asarray(mean) * 255.0), 0, 255).astype(np.uint8)

    @classmethod
    def from_config(cls, config: FastsamClipConfig) -> FastsamClipBackend:
        """Load both models from local files or the Hugging Face cache, never the network.

        Raises :class:`MissingModelError` (one line: what is missing and how to get it) when a model is
        not there or is not the kind of model expected.
        """
        device = resolve_device(config.torch_device)
        segmenter = _load_fastsam(config.segmenter_path, device)
        clip, tokenizer, image_processor = _load_clip(config)
        log.info(
            "memory backend fastsam_clip: FastSAM %s, CLIP %s on %s",
            config.segmenter_path,
            config.clip_hf_model_id if config.clip_model_path is None else config.clip_model_path,
            device,
        )
        return cls(segmenter, clip.to(device), tokenizer, image_processor, config)

    @property
    def device(self) -> str:
        return str(self._device)

    def segment(
        self, rgb: np.ndarray, depth_m: np.ndarray, K: np.ndarray, truth: SimTruth | None
    ) -> SegmentSet:
        """Segments of ``rgb`` (smaller masks drawn over larger ones) with one CLIP embedding each."""
        height, width = rgb.shape[:2]
        masks, confidences = self.masks(rgb)
        if len(masks) == 0:
            return SegmentSet.empty(height, width, self.embedding_dim)
        order = np.argsort(-masks.reshape(len(masks), -1).sum(axis=1), kind="stable")
        painted = np.zeros((height, width), np.int32)
        for k, index in enumerate(order, start=1):
            painted[masks[index]] = k
        visible = np.bincount(painted.ravel(), minlength=len(order) + 1)[1:]
        kept = np.flatnonzero(visible >= self._config.min_segment_px)
        if kept.size == 0:
            return SegmentSet.empty(height, width, self.embedding_dim)
        lookup = np.zeros(len(order) + 1, np.int32)
        lookup[kept + 1] = np.arange(1, kept.size + 1, dtype=np.int32)
        segment_ids = lookup[painted]
        crops = [self._masked_crop(rgb, segment_ids == k) for k in range(1, kept.size + 1)]
        embeddings = self._embed_crops(crops)
        conf = np.clip(confidences[order[kept]], _MIN_CONFIDENCE, 1.0).astype(np.float32)
        return SegmentSet(segment_ids, embeddings, conf)

    def masks(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """FastSAM's masks (n, H, W) bool at the frame's resolution and their confidences (n,)."""
        cfg = self._config
        (result,) = self._segmenter.predict(
            np.ascontiguousarray(rgb[..., ::-1]),  # ultralytics reads numpy images as BGR
            imgsz=cfg.imgsz_px,
            conf=cfg.conf_threshold,
            iou=cfg.iou_threshold,
            max_det=cfg.max_segments,
            retina_masks=True,
            device=self.device,
            verbose=False,
        )
        if result.masks is None or result.boxes is None or len(result.boxes) == 0:
            return np.zeros((0, *rgb.shape[:2]), bool), np.zeros(0, np.float32)
        masks = result.masks.data.cpu().numpy() > 0.5
        if masks.shape[1:] != rgb.shape[:2]:
            raise RuntimeError(f"FastSAM returned masks of {masks.shape[1:]} for a {rgb.shape[:2]} frame")
        return masks, result.boxes.conf.float().cpu().numpy()

    def _masked_crop(self, rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """The mask's bounding box, outside pixels filled with the model's mean colour, padded square."""
        rows, cols = np.nonzero(mask)
        top, bottom, left, right = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
        crop = np.where(mask[top:bottom, left:right, None], rgb[top:bottom, left:right], self._fill)
        side = max(crop.shape[0], crop.shape[1])
        square = np.empty((side, side, 3), np.uint8)
        square[:] = self._fill
        y0, x0 = (side - crop.shape[0]) // 2, (side - crop.shape[1]) // 2
        square[y0 : y0 + crop.shape[0], x0 : x0 + crop.shape[1]] = crop
        return square

    @torch.inference_mode()
    def _embed_crops(self, crops: list[np.ndarray]) -> np.ndarray:
        rows = []
        for start in range(0, len(crops), self._config.crop_batch):
            pixels = self._image_processor(
                images=crops[start : start + self._config.crop_batch],
                input_data_format="channels_last",
                return_tensors="pt",
            )["pixel_values"].to(self._device, self._clip.dtype)
            features = _features(self._clip.get_image_features(pixel_values=pixels))
            rows.append(functional.normalize(features.float(), dim=-1).cpu().numpy())
        return np.concatenate(rows).astype(np.float32)


def _load_fastsam(path: Path | None, device: torch.device) -> Any:
    from ultralytics import FastSAM

    hint = f"{ultralytics_download_hint(FASTSAM_WEIGHTS)}; set memory.fastsam_clip.segmenter_path to it"
    if path is None:
        raise MissingModelError(f"memory backend fastsam_clip: no FastSAM checkpoint configured; {hint}")
    if not path.is_file():
        raise MissingModelError(f"memory backend fastsam_clip: FastSAM checkpoint {path} not found; {hint}")
    try:
        model = FastSAM(str(path))
    except Exception as exc:  # ultralytics raises many types for a file that is not its checkpoint
        raise MissingModelError(
            f"memory backend fastsam_clip: {path} is not a FastSAM checkpoint ({type(exc).__name__}: "
            f"{str(exc).splitlines()[0] if str(exc) else ''}); {hint}"
        ) from exc
    if model.task != "segment":
        raise MissingModelError(
            f"memory backend fastsam_clip: {path} is a {model.task} model, not a segmentation one; {hint}"
        )
    model.to(device)
    return model


def _load_clip(config: FastsamClipConfig) -> tuple[Any, Any, Any]:
    """(model, tokenizer, image processor) from ``clip_model_path`` or the HF cache of ``clip_hf_model_id``."""
    from transformers import AutoImageProcessor, AutoModel, AutoTokenizer

    hint = hf_download_hint(config.clip_hf_model_id)
    if config.clip_model_path is not None:
        source = str(config.clip_model_path)
        if not config.clip_model_path.is_dir():
            raise MissingModelError(f"memory backend fastsam_clip: CLIP folder {source} not found; {hint}")
    else:
        source = config.clip_hf_model_id
    try:
        model = AutoModel.from_pretrained(source, local_files_only=True)
        tokenizer = AutoTokenizer.from_pretrained(source, local_files_only=True)
        image_processor = AutoImageProcessor.from_pretrained(source, local_files_only=True)
    except (OSError, ValueError) as exc:
        raise MissingModelError(
            f"memory backend fastsam_clip: CLIP model {source} not available ({str(exc).splitlines()[0]}); {hint}"
        ) from exc
    if model.config.model_type not in ("clip", "siglip"):
        raise MissingModelError(
            f"memory backend fastsam_clip: {source} is a {model.config.model_type} model, not CLIP or SigLIP; "
            f"{hint}"
        )
    return model, tokenizer, image_processor

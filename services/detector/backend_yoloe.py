"""The real detector: ultralytics YOLO-E with a text prompt, giving boxes, confidences and instance masks.

YOLO-E is prompted with a text embedding from MobileCLIP's text tower (passed through the model's own
prompt head). Ultralytics would download that text model on first use, which a robot without internet
cannot, so this backend gets prompt embeddings in one of two honest ways:

1. ``text_embeddings_path``: an NPZ written by ``YOLOE.save_prompt_embeddings`` on a machine that has
   the text model (``model.set_classes(names); model.save_prompt_embeddings("prompts.npz")``); the
   file is bound to the checkpoint it was made with, as ultralytics binds it.
2. ``text_model_path``: a local MobileCLIP TorchScript file, run through ultralytics' own text-model
   class and prompt head for prompts the NPZ lacks (this needs ultralytics' CLIP tokenizer package).

Projecting some other sentence embedding to 512 dimensions would not be YOLO-E's text space, so there is
no such fallback: a prompt with no embedding is refused with a message saying how to add it.
"""

from __future__ import annotations

import importlib.util
import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sage.common.model_files import YOLOE_WEIGHTS, MissingModelError, ultralytics_download_hint
from sage.common.sim_truth import SimTruth
from sage.common.torch_device import resolve_device

from .config import YoloeConfig
from .core import Detections2D

log = logging.getLogger(__name__)

EMBEDDING_FILE_KEYS = {"embeddings", "names", "model"}


def checkpoint_id(source: str | Path) -> str:
    """The name ultralytics binds prompt embeddings to: the checkpoint's stem without ``-seg``."""
    stem = Path(source).stem
    return stem.removesuffix("-seg")


def prompt_key(prompt: str) -> str:
    """Prompts match embedding names case- and whitespace-insensitively."""
    return " ".join(prompt.lower().split())


def load_prompt_embeddings(path: Path, model_id: str, embed_dim: int) -> dict[str, np.ndarray]:
    """Read an NPZ of ``YOLOE.save_prompt_embeddings`` into ``{prompt key: (embed_dim,) float32}``.

    Raises ValueError when the file's layout is not that one, when it was made for another checkpoint
    (a YOLO-E model's prompt head is part of the embedding), or when the embeddings are not finite.
    """
    if not path.is_file():
        raise MissingModelError(
            f"detector backend yoloe: yoloe.text_embeddings_path {path} does not exist; write it with "
            "`sage models yoloe-prompts`"
        )
    with np.load(path, allow_pickle=False) as data:
        if set(data.files) != EMBEDDING_FILE_KEYS:
            raise ValueError(
                f"{path} must hold exactly {sorted(EMBEDDING_FILE_KEYS)}, found {sorted(data.files)}"
            )
        embeddings, names, model = data["embeddings"], data["names"], str(data["model"])
    if model != model_id:
        raise ValueError(
            f"{path} holds embeddings for checkpoint {model!r}, but the detector runs {model_id!r}"
        )
    if embeddings.ndim != 3 or embeddings.shape[0] != 1 or embeddings.shape[2] != embed_dim:
        raise ValueError(f"{path}: embeddings must have shape (1, n, {embed_dim}), got {embeddings.shape}")
    if names.ndim != 1 or len(names) != embeddings.shape[1]:
        raise ValueError(f"{path}: {len(names)} names for {embeddings.shape[1]} embeddings")
    if not np.isfinite(embeddings).all():
        raise ValueError(f"{path}: embeddings must be finite")
    return {prompt_key(str(n)): embeddings[0, i].astype(np.float32) for i, n in enumerate(names)}


def _missing_weights_message(what: str) -> str:
    return (
        f"detector backend yoloe: YOLO-E weights {what}; {ultralytics_download_hint(YOLOE_WEIGHTS)}; set "
        "detector.yoloe.weights_path to it (without weights, use detector backend sim)"
    )


class YoloeDetectorBackend:
    """Text-prompted YOLO-E instance segmentation at the network's input size (see module docstring)."""

    def __init__(
        self,
        model: Any,
        model_id: str,
        prompt_embeddings: Mapping[str, np.ndarray],
        conf_threshold: float,
        max_detections: int,
        imgsz: int = 640,
        iou_threshold: float = 0.7,
        text_model_path: Path | None = None,
    ) -> None:
        """Wrap a loaded ``ultralytics.YOLOE`` segmentation model and its prompt embeddings."""
        self._model = model
        self.model_id = model_id
        self._embeddings = dict(prompt_embeddings)
        self.conf_threshold = conf_threshold
        self.max_detections = max_detections
        self.imgsz = imgsz
        self.iou_threshold = iou_threshold
        self._text_model_path = text_model_path
        self._active_prompt: str | None = None

    @classmethod
    def from_config(
        cls, config: YoloeConfig, device: str, conf_threshold: float, max_detections: int
    ) -> YoloeDetectorBackend:
        """Load the checkpoint (or build random weights from a yaml) and the prompt embeddings.

        Raises MissingModelError (one line) saying how to provide the weights when they are not there, and
        RuntimeError when a text model is configured but ultralytics' CLIP package is missing.
        """
        from ultralytics import YOLOE

        if config.weights_path is not None:
            if not config.weights_path.is_file():
                raise MissingModelError(_missing_weights_message(f"not found at {config.weights_path}"))
            source: str | Path = config.weights_path
        elif config.random_weights_yaml is not None:
            log.warning(
                "YOLO-E built from %s with random weights: detections are meaningless",
                config.random_weights_yaml,
            )
            source = config.random_weights_yaml
        else:
            raise MissingModelError(_missing_weights_message("are not configured"))
        if config.text_model_path is not None:
            if not config.text_model_path.is_file():
                raise MissingModelError(
                    f"detector backend yoloe: yoloe.text_model_path {config.text_model_path} does not exist"
                )
            if importlib.util.find_spec("clip") is None:
                raise RuntimeError(
                    "yoloe.text_model_path needs ultralytics' CLIP tokenizer package, which is not installed "
                    "(pip install git+https://github.com/ultralytics/CLIP.git); or precompute the prompts "
                    "into yoloe.text_embeddings_path"
                )
        model: Any = YOLOE(str(source))
        model.to(resolve_device(device))
        model_id = checkpoint_id(source)
        embed_dim = int(model.model.model[-1].embed)
        embeddings = (
            load_prompt_embeddings(config.text_embeddings_path, model_id, embed_dim)
            if config.text_embeddings_path is not None
            else {}
        )
        log.info("YOLO-E %s on %s with %d precomputed prompts", model_id, model.device, len(embeddings))
        return cls(
            model,
            model_id,
            embeddings,
            conf_threshold,
            max_detections,
            config.imgsz_px,
            config.iou_threshold,
            config.text_model_path,
        )

    @property
    def device(self) -> str:
        return str(next(self._model.model.parameters()).device)

    @property
    def known_prompts(self) -> list[str]:
        return sorted(self._embeddings)

    def prompt_embedding(self, prompt: str) -> torch.Tensor:
        """The (1, 1, D) prompt embedding: from the NPZ, else from the local text model, else an error."""
        key = prompt_key(prompt)
        if key not in self._embeddings:
            if self._text_model_path is None:
                raise ValueError(
                    f"no YOLO-E text embedding for prompt {prompt!r} (known: {self.known_prompts}); add it to "
                    "detector.yoloe.text_embeddings_path with YOLOE.set_classes([...]) and "
                    "save_prompt_embeddings on a machine with the MobileCLIP text model, or set "
                    "detector.yoloe.text_model_path"
                )
            self._embeddings[key] = self._encode_with_text_model(prompt)
        return torch.from_numpy(self._embeddings[key]).reshape(1, 1, -1).to(self.device)

    def _encode_with_text_model(self, prompt: str) -> np.ndarray:
        """Ultralytics' own path: MobileCLIP text tower, then the checkpoint's prompt head."""
        from ultralytics.nn.text_model import MobileCLIPTS

        inner = self._model.model
        if getattr(inner, "clip_model", None) is None:
            inner.clip_model = MobileCLIPTS(torch.device(self.device), weight=str(self._text_model_path))
        embedding = inner.get_text_pe([prompt], cache_clip_model=True)
        return embedding[0, 0].float().cpu().numpy()

    def detect(
        self, rgb: np.ndarray, depth: np.ndarray, prompt: str, truth: SimTruth | None, seq: int
    ) -> Detections2D:
        """One forward pass at ``imgsz``; masks come back at the frame's resolution (retina masks)."""
        if self._active_prompt != prompt:
            self._model.set_classes([prompt], self.prompt_embedding(prompt))
            self._active_prompt = prompt
        height, width = rgb.shape[:2]
        on_cuda = self.device.startswith("cuda")
        (result,) = self._model.predict(
            np.ascontiguousarray(rgb[..., ::-1]),  # ultralytics reads numpy images as BGR
            imgsz=self.imgsz,
            conf=self.conf_threshold,
            iou=self.iou_threshold,
            max_det=self.max_detections,
            retina_masks=True,
            quantize=16 if on_cuda else 32,
            device=self.device,
            verbose=False,
        )
        if result.boxes is None or len(result.boxes) == 0 or result.masks is None:
            return Detections2D.empty(height, width, with_truth=False)
        masks = result.masks.data.cpu().numpy() > 0.5
        if masks.shape[1:] != (height, width):
            raise RuntimeError(f"YOLO-E returned masks of {masks.shape[1:]} for a {height}x{width} frame")
        scores = result.boxes.conf.float().cpu().numpy().astype(np.float32)
        order = np.argsort(-scores, kind="stable")
        return Detections2D(
            boxes=result.boxes.xyxy.float().cpu().numpy().astype(np.float32)[order],
            scores=scores[order],
            masks=masks[order],
            labels=(prompt,) * len(order),
        )

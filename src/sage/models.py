"""Model discovery for ``sage models``: what each real backend needs, where it looks, and what is there.

Three backends load real models: the scorer's ``blip2``, the detector's ``yoloe`` and the memory's
``fastsam_clip``. Each needs a few items (a Hugging Face model folder or cache entry, an ultralytics
checkpoint, a prompt-embedding file); :func:`model_items` reads the services' effective configs (the
built-in defaults, ``--set`` overrides and the ``SAGE_<SERVICE>__...`` environment, exactly as ``sage
run`` builds them) and reports for each item where the backend will look and whether it is there,
with the shapes of what it found. Nothing is loaded and nothing is downloaded: the backends' own
loaders refuse wrong files when the services start (one line, exit code 5).

:func:`write_yoloe_prompts` writes the detector's prompt-embedding file from a local YOLO-E checkpoint
and MobileCLIP text model, with ultralytics' own ``set_classes`` and ``save_prompt_embeddings``.
"""

from __future__ import annotations

import importlib.util
import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sage.common.config import load_config
from sage.common.model_files import (
    FASTSAM_WEIGHTS,
    MOBILECLIP_TEXT_MODEL,
    YOLOE_WEIGHTS,
    MissingModelError,
    hf_cached_snapshot,
    hf_download_hint,
    ultralytics_download_hint,
)

REAL_BACKENDS = {"scorer": "blip2", "detector": "yoloe", "memory": "fastsam_clip"}
"""The real (model-backed) backend of each perception service."""


@dataclass(frozen=True)
class ModelItem:
    """One thing a real backend needs: where it looks, whether it is there, and how to get it."""

    service: str
    backend: str
    item: str
    config_key: str
    looks_in: str
    found: bool
    detail: str
    get: str
    configured: bool
    """Whether the service's effective config selects this backend (what ``check --configured`` checks)."""

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def service_configs(overrides: Sequence[str] = ()) -> dict[str, Any]:
    """The effective configs of scorer, detector and memory; ``overrides`` are ``service.key=value``."""
    from sage.registry import service_class

    per_service: dict[str, list[str]] = {name: [] for name in REAL_BACKENDS}
    for item in overrides:
        service, _, rest = item.partition(".")
        if service not in per_service or not rest:
            raise ValueError(
                f"override {item!r} must look like SERVICE.key=value, SERVICE one of {list(per_service)}"
            )
        per_service[service].append(rest)
    return {
        name: load_config(service_class(name).config_model, name, None, per_service[name])
        for name in REAL_BACKENDS
    }


def model_items(configs: dict[str, Any]) -> list[ModelItem]:
    """Every item of the three real backends, as the services' ``configs`` would load them."""
    scorer, detector, memory = configs["scorer"], configs["detector"], configs["memory"]
    return [
        *_blip2(scorer.blip2, scorer.backend == "blip2"),
        *_yoloe(detector.yoloe, detector.backend == "yoloe"),
        *_fastsam_clip(memory.fastsam_clip, memory.backend == "fastsam_clip"),
    ]


def _hf_item(
    service: str, backend: str, item: str, key: str, path: Path | None, model_id: str, configured: bool
) -> ModelItem:
    """A Hugging Face model: the folder ``path`` if set, else the cache entry of ``model_id``."""
    if path is not None:
        looks_in, folder = str(path), path if (path / "config.json").is_file() else None
    else:
        looks_in, folder = f"Hugging Face cache entry {model_id}", hf_cached_snapshot(model_id)
    detail = _hf_shapes(folder / "config.json") if folder is not None else "no config.json there"
    if path is None:
        get = f"{hf_download_hint(model_id)}, or set {key} to a save_pretrained folder"
    else:
        get = f"on a machine with internet run `hf download {model_id} --local-dir {path.name}` and copy that folder to {path}"
    return ModelItem(service, backend, item, key, looks_in, folder is not None, detail, get, configured)


def _hf_shapes(config_file: Path) -> str:
    """The shapes a model's config.json declares (read without loading any weights)."""
    config = json.loads(config_file.read_text())
    vision = config.get("vision_config") or {}
    parts = [str(config.get("model_type", "?"))]
    if vision:
        parts.append(
            f"vision {vision.get('hidden_size', '?')}-d x {vision.get('num_hidden_layers', '?')} layers at "
            f"{vision.get('image_size', '?')} px / patch {vision.get('patch_size', '?')}"
        )
    for name in ("num_query_tokens", "image_text_hidden_size", "projection_dim"):
        if name in config:
            parts.append(f"{name} {config[name]}")
    return ", ".join(parts)


def _file_item(
    service: str, backend: str, item: str, key: str, path: Path | None, get: str, configured: bool
) -> ModelItem:
    if path is None:
        return ModelItem(
            service, backend, item, key, "nowhere yet", False, f"{key} is not set", get, configured
        )
    found = path.is_file()
    detail = f"{path.stat().st_size / 1e6:.1f} MB" if found else "no such file"
    return ModelItem(service, backend, item, key, str(path), found, detail, get, configured)


def _blip2(config: Any, configured: bool) -> list[ModelItem]:
    return [
        _hf_item(
            "scorer",
            "blip2",
            "BLIP-2 retrieval model and processor",
            "scorer.blip2.model_path",
            config.model_path,
            config.hf_model_id,
            configured,
        )
    ]


def _yoloe(config: Any, configured: bool) -> list[ModelItem]:
    get = f"{ultralytics_download_hint(YOLOE_WEIGHTS)}; set detector.yoloe.weights_path to it"
    if config.weights_path is None and config.random_weights_yaml is not None:
        weights = ModelItem(
            "detector",
            "yoloe",
            "YOLO-E segmentation checkpoint",
            "detector.yoloe.random_weights_yaml",
            config.random_weights_yaml,
            True,
            "random weights built from the yaml: detections are meaningless",
            get,
            configured,
        )
    else:
        key = "detector.yoloe.weights_path"
        weights = _file_item(
            "detector", "yoloe", "YOLO-E segmentation checkpoint", key, config.weights_path, get, configured
        )
    prompts_get = (
        f"sage models yoloe-prompts --weights {YOLOE_WEIGHTS} --text-model {MOBILECLIP_TEXT_MODEL} "
        "--out prompts.npz PROMPT... (on a machine with the MobileCLIP text model), then set "
        "detector.yoloe.text_embeddings_path"
    )
    key = "detector.yoloe.text_embeddings_path"
    if config.text_embeddings_path is None and config.text_model_path is not None:
        prompts = _file_item(
            "detector",
            "yoloe",
            "YOLO-E prompt text model (MobileCLIP)",
            "detector.yoloe.text_model_path",
            config.text_model_path,
            prompts_get,
            configured,
        )
    else:
        prompts = _file_item(
            "detector",
            "yoloe",
            "YOLO-E prompt embeddings",
            key,
            config.text_embeddings_path,
            prompts_get,
            configured,
        )
        if prompts.found:
            prompts = _with_prompt_names(prompts)
    return [weights, prompts]


def _with_prompt_names(item: ModelItem) -> ModelItem:
    """Add the prompts and checkpoint an embedding file holds (a file of another layout says so)."""
    try:
        with np.load(item.looks_in, allow_pickle=False) as data:
            names, model = [str(n) for n in data["names"]], str(data["model"])
            shape = data["embeddings"].shape
    except (OSError, ValueError, KeyError) as exc:
        return ModelItem(
            **(item.as_dict() | {"found": False, "detail": f"not a prompt-embedding file: {exc}"})
        )
    detail = f"{len(names)} prompts for checkpoint {model}, embeddings {shape}: {', '.join(names[:8])}"
    return ModelItem(**(item.as_dict() | {"detail": detail + (" ..." if len(names) > 8 else "")}))


def _fastsam_clip(config: Any, configured: bool) -> list[ModelItem]:
    get = f"{ultralytics_download_hint(FASTSAM_WEIGHTS)}; set memory.fastsam_clip.segmenter_path to it"
    key = "memory.fastsam_clip.segmenter_path"
    return [
        _file_item(
            "memory", "fastsam_clip", "FastSAM checkpoint", key, config.segmenter_path, get, configured
        ),
        _hf_item(
            "memory",
            "fastsam_clip",
            "CLIP-family model (CLIPModel or SiglipModel) and processor",
            "memory.fastsam_clip.clip_model_path",
            config.clip_model_path,
            config.clip_hf_model_id,
            configured,
        ),
    ]


def write_yoloe_prompts(weights: Path, text_model: Path, prompts: Sequence[str], out: Path) -> Path:
    """Embed ``prompts`` with a YOLO-E checkpoint's own text path and write ``YOLOE.save_prompt_embeddings``.

    Ultralytics' path: MobileCLIP's text tower (a local TorchScript file), then the checkpoint's prompt
    head; the file is bound to the checkpoint, as the detector checks when it loads it.
    """
    if not prompts:
        raise ValueError("give at least one prompt")
    if not weights.is_file():
        raise MissingModelError(
            f"YOLO-E checkpoint {weights} not found; {ultralytics_download_hint(YOLOE_WEIGHTS)}"
        )
    if not text_model.is_file():
        raise MissingModelError(
            f"MobileCLIP text model {text_model} not found; "
            f"{ultralytics_download_hint(MOBILECLIP_TEXT_MODEL)}"
        )
    if importlib.util.find_spec("clip") is None:
        raise MissingModelError(
            "the MobileCLIP text model needs ultralytics' CLIP tokenizer package, which is not installed: "
            "pip install git+https://github.com/ultralytics/CLIP.git"
        )
    import torch
    from ultralytics import YOLOE
    from ultralytics.nn.text_model import MobileCLIPTS

    model: Any = YOLOE(str(weights))
    model.model.clip_model = MobileCLIPTS(torch.device("cpu"), weight=str(text_model))
    names = list(dict.fromkeys(" ".join(p.split()) for p in prompts))
    model.set_classes(names, model.model.get_text_pe(names, cache_clip_model=True))
    out.parent.mkdir(parents=True, exist_ok=True)
    return Path(model.save_prompt_embeddings(out))

"""Choosing the torch device for a model backend (scorer, detector)."""

from __future__ import annotations

import logging

import torch

log = logging.getLogger(__name__)


def resolve_device(requested: str) -> torch.device:
    """``cuda`` when asked for and present; otherwise the CPU, with a warning if CUDA was asked for.

    Falling back instead of failing keeps a GPU config usable on a laptop; the warning and the
    backend's ``device`` property (shown by ``sage ping``) say where the model really runs.
    """
    if requested == "cuda":
        if torch.cuda.is_available():
            return torch.device("cuda")
        log.warning("device cuda was requested but no CUDA device is available; running on the CPU")
    return torch.device("cpu")

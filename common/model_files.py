"""Where real model backends find their weights, and the one error they raise when weights are not there.

Models are never downloaded at run time (a robot often has no internet): a backend loads from a local
folder or file named in its config, or from the local Hugging Face cache (``$HF_HUB_CACHE``, by default
``~/.cache/huggingface/hub``). When they are missing it raises :class:`MissingModelError`, whose one-line
message says what is missing and the command that fetches it on a machine with internet; ``sage run``
prints that line and exits with :attr:`ExitCode.MISSING_MODEL` (no traceback), and ``sage models
check`` reports the same lines for every configured backend before anything starts.
"""

from __future__ import annotations

from pathlib import Path

from sage.common.exit_codes import ExitCode

YOLOE_WEIGHTS = "yoloe-11s-seg.pt"
"""The YOLO-E checkpoint the hints name (any YOLO-E segmentation checkpoint works)."""
FASTSAM_WEIGHTS = "FastSAM-s.pt"
"""The FastSAM checkpoint the hints name (FastSAM-x.pt is the larger variant)."""
MOBILECLIP_TEXT_MODEL = "mobileclip_blt.ts"
"""The MobileCLIP text model YOLO-E's text prompts go through."""


class MissingModelError(FileNotFoundError):
    """A model, checkpoint or weight file a backend needs is not on this machine (or is not a model)."""

    exit_code = ExitCode.MISSING_MODEL


def hf_hub_cache() -> Path:
    """The Hugging Face hub cache this process reads (``HF_HUB_CACHE``, ``HF_HOME/hub`` or the default)."""
    from huggingface_hub.constants import HF_HUB_CACHE

    return Path(HF_HUB_CACHE)


def hf_cached_snapshot(model_id: str) -> Path | None:
    """The newest cached snapshot folder of ``model_id`` that holds a ``config.json``; None if absent."""
    snapshots = hf_hub_cache() / f"models--{model_id.replace('/', '--')}" / "snapshots"
    if not snapshots.is_dir():
        return None
    found = [d for d in snapshots.iterdir() if (d / "config.json").is_file()]
    return max(found, key=lambda d: d.stat().st_mtime) if found else None


def hf_download_hint(model_id: str) -> str:
    """How to get a Hugging Face model onto a machine without internet (``hf`` replaced ``huggingface-cli``)."""
    return (
        f"on a machine with internet run `hf download {model_id}` and copy its Hugging Face cache "
        f"(~/.cache/huggingface/hub) to {hf_hub_cache()} here"
    )


def ultralytics_download_hint(weights: str) -> str:
    """How to get an ultralytics checkpoint (they are release assets, not Hugging Face models)."""
    return (
        f"on a machine with internet download {weights} (`yolo predict model={weights}` fetches it, or take it "
        "from https://github.com/ultralytics/assets/releases) and copy the file here"
    )

"""``sage bench perception``: per-frame latency of every scorer and detector backend on this machine.

The sim backends run on a synthetic 320x240 frame (the simulator's default resolution). The real models
have no weights here, so they are built with random weights at the real architecture's shape and run
at their real input sizes: BLIP-2 ITC (ViT-g/14 + Q-Former, as Salesforce/blip2-itm-vit-g) at 224x224,
YOLO-E (11s by default) at 640. Latency does not depend on the weights' values, so these figures stand
for the real models on the same hardware; what the models detect does not.

The random-model and synthetic-frame builders here are also what the tests use, so the benchmark and
the tests exercise the same objects.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from sage.common.geometry.camera import pinhole_from_hfov
from sage.common.sim_truth import SimTruth

BERT_SPECIAL_TOKENS = ("[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]")
PROMPT_WORDS = (
    "a",
    "an",
    "the",
    "bed",
    "chair",
    "sofa",
    "couch",
    "toilet",
    "door",
    "leading",
    "to",
    "of",
    "in",
)


@dataclass(frozen=True)
class SyntheticObject:
    """A box-shaped instance in a synthetic frame: pixel rows and columns it covers, and its depth."""

    instance_id: int
    category: str
    rows: tuple[int, int]
    cols: tuple[int, int]
    depth_m: float


@dataclass(frozen=True)
class SyntheticFrame:
    rgb: np.ndarray
    depth: np.ndarray
    truth: SimTruth
    K: np.ndarray
    T_map_cam: np.ndarray


def synthetic_frame(
    objects: Sequence[SyntheticObject],
    room_type: str = "",
    height: int = 240,
    width: int = 320,
    background_depth_m: float = 4.0,
    hfov_deg: float = 79.0,
) -> SyntheticFrame:
    """A frame of flat coloured boxes at given depths in front of a wall, with its sim ground truth.

    The camera sits at the map origin looking along +x at 0.88 m height (optical z along map x).
    """
    ids = np.zeros((height, width), dtype=np.int32)
    depth = np.full((height, width), background_depth_m, dtype=np.float32)
    rgb = np.full((height, width, 3), 128, dtype=np.uint8)
    for obj in objects:
        rows, cols = slice(*obj.rows), slice(*obj.cols)
        ids[rows, cols] = obj.instance_id
        depth[rows, cols] = obj.depth_m
        rgb[rows, cols] = (37 * obj.instance_id % 256, 91 * obj.instance_id % 256, 53 * obj.instance_id % 256)
    K = pinhole_from_hfov(width, height, hfov_deg)
    T = np.eye(4)
    T[:3, :3] = np.array(
        [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]
    )  # optical -> map (x fwd, z up)
    T[2, 3] = 0.88
    categories = {obj.instance_id: obj.category for obj in objects}
    return SyntheticFrame(rgb, depth, SimTruth(ids, categories, room_type), K, T)


def write_bert_vocab(folder: Path, size: int) -> Path:
    """A BERT WordPiece vocab of ``size`` entries: special tokens, a few prompt words, then fillers."""
    words = [*BERT_SPECIAL_TOKENS, *PROMPT_WORDS]
    words += [f"tok{i}" for i in range(max(0, size - len(words)))]
    path = folder / "vocab.txt"
    path.write_text("\n".join(words[:size]) + "\n")
    return path


def random_blip2(folder: Path, shape: Literal["tiny", "real"]) -> tuple[Any, Any, Any]:
    """A randomly initialised ``Blip2ForImageTextRetrieval`` with its image processor and tokenizer.

    ``real`` has Salesforce/blip2-itm-vit-g's shape (ViT-g/14 at 224 px, 12-layer Q-Former, 32 queries,
    256-d ITC space, about 1.2 billion parameters); ``tiny`` is a two-layer model at 32 px for tests.
    ``folder`` receives the tokenizer's vocab file.
    """
    from transformers import BertTokenizer, Blip2Config, Blip2ForImageTextRetrieval, BlipImageProcessor

    if shape == "real":
        vocab_size, image_px = 30523, 224
        config = Blip2Config(
            qformer_config={"use_qformer_text_input": True, "vocab_size": vocab_size},
            num_query_tokens=32,
            image_text_hidden_size=256,
        )
    else:
        vocab_size, image_px = 64, 32
        config = Blip2Config(
            vision_config={
                "hidden_size": 32,
                "intermediate_size": 37,
                "num_hidden_layers": 2,
                "num_attention_heads": 4,
                "image_size": image_px,
                "patch_size": 8,
            },
            qformer_config={
                "vocab_size": vocab_size,
                "hidden_size": 32,
                "num_hidden_layers": 2,
                "num_attention_heads": 4,
                "intermediate_size": 37,
                "encoder_hidden_size": 32,
                "max_position_embeddings": 64,
                "use_qformer_text_input": True,
            },
            num_query_tokens=4,
            image_text_hidden_size=16,
        )
    tokenizer = BertTokenizer(str(write_bert_vocab(folder, vocab_size)))
    image_processor = BlipImageProcessor(size={"height": image_px, "width": image_px})
    model = Blip2ForImageTextRetrieval(config).eval()
    return model, image_processor, tokenizer


def random_prompt_embeddings(model: Any, names: Sequence[str], path: Path, seed: int = 0) -> Path:
    """Standard normal prompt embeddings for ``names``, saved with ``YOLOE.save_prompt_embeddings``."""
    import torch

    generator = torch.Generator().manual_seed(seed)
    embed_dim = int(model.model.model[-1].embed)
    embeddings = torch.randn(1, len(names), embed_dim, generator=generator)
    model.set_classes(list(names), embeddings)
    return Path(model.save_prompt_embeddings(path))


def _median_ms(call: Callable[[], object], repeats: int, warmup: int = 1) -> dict[str, float]:
    for _ in range(warmup):
        call()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return {
        "median_ms": 1000.0 * statistics.median(times),
        "min_ms": 1000.0 * min(times),
        "max_ms": 1000.0 * max(times),
        "repeats": repeats,
    }


def _bench_frame() -> SyntheticFrame:
    objects = [
        SyntheticObject(1, "bed", (120, 220), (40, 200), 2.5),
        SyntheticObject(2, "chair", (100, 200), (220, 280), 1.8),
        SyntheticObject(3, "tv", (40, 90), (120, 190), 3.5),
        SyntheticObject(4, "plant", (140, 230), (290, 318), 2.0),
        SyntheticObject(5, "cabinet", (60, 160), (0, 35), 3.0),
    ]
    return synthetic_frame(objects, room_type="bedroom")


def _machine() -> dict[str, Any]:
    import torch

    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "python": platform.python_version(),
        "torch": torch.__version__,
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``sage bench perception``."""
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per backend (median reported)")
    parser.add_argument(
        "--blip2-shape",
        choices=("real", "tiny", "none"),
        default="real",
        help="BLIP-2 at blip2-itm-vit-g's shape (about 5 GB of memory), a tiny one, or skip it",
    )
    parser.add_argument(
        "--yoloe-yaml", default="yoloe-11s-seg.yaml", help="YOLO-E architecture; 'none' skips it"
    )


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Median per-frame latency of each backend's core call on the CPU; see the module docstring."""
    from sage.services.detector.config import DetectorConfig
    from sage.services.detector.core import DETECTOR_BACKENDS, DetectorCore
    from sage.services.scorer.config import ScorerConfig
    from sage.services.scorer.core import SCORER_BACKENDS, ScorerCore

    repeats = int(args.repeats)
    frame = _bench_frame()
    prompts = ["bed", "a door leading to a bed"]
    results: dict[str, Any] = {"machine": _machine(), "backends": {}}
    backends: dict[str, Any] = results["backends"]

    scorer_config = ScorerConfig(backend="sim")
    scorer = ScorerCore(scorer_config, SCORER_BACKENDS.build(scorer_config))
    backends["scorer.sim"] = {
        "input": "320x240, 2 prompts",
        **_median_ms(lambda: scorer.score(frame.rgb, prompts, frame.truth), repeats * 10),
    }
    detector_config = DetectorConfig(backend="sim")
    detector = DetectorCore(detector_config, DETECTOR_BACKENDS.build(detector_config))
    seqs = iter(range(10**9))
    backends["detector.sim"] = {
        "input": "320x240, with 3D lifting",
        **_median_ms(
            lambda: detector.detect(
                frame.rgb, frame.depth, frame.K, frame.T_map_cam, "bed", frame.truth, next(seqs)
            ),
            repeats * 10,
        ),
    }
    if args.blip2_shape != "none":
        backends[f"scorer.blip2.{args.blip2_shape}"] = _bench_blip2(args.blip2_shape, frame, prompts, repeats)
    if args.yoloe_yaml != "none":
        backends[f"detector.yoloe.{Path(args.yoloe_yaml).stem}"] = _bench_yoloe(
            args.yoloe_yaml, frame, repeats
        )
    return results


def _bench_blip2(
    shape: Literal["tiny", "real"], frame: SyntheticFrame, prompts: list[str], repeats: int
) -> dict:
    from sage.services.scorer.backend_blip2 import Blip2ScorerBackend
    from sage.services.scorer.config import ScorerConfig
    from sage.services.scorer.core import ScorerCore

    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        model, image_processor, tokenizer = random_blip2(Path(folder), shape)
        build_s = time.perf_counter() - start
    backend = Blip2ScorerBackend(model, image_processor, tokenizer, max_text_tokens=35)
    core = ScorerCore(ScorerConfig(backend="blip2"), backend)
    side = image_processor.size["height"]
    timing = _median_ms(lambda: core.score(frame.rgb, prompts, None), repeats)
    return {
        "input": f"{side}x{side} (resized from 320x240), 2 cached prompts",
        "parameters": sum(p.numel() for p in model.parameters()),
        "build_s": build_s,
        **timing,
    }


def _bench_yoloe(yaml_name: str, frame: SyntheticFrame, repeats: int) -> dict:
    import torch

    from sage.services.detector.config import DetectorConfig, YoloeConfig
    from sage.services.detector.core import DETECTOR_BACKENDS, DetectorCore

    # ultralytics prints its settings banner and notices on stdout, which must stay pure JSON
    with tempfile.TemporaryDirectory() as folder, contextlib.redirect_stdout(sys.stderr):
        os.environ.setdefault("YOLO_CONFIG_DIR", folder)
        from ultralytics import YOLOE

        torch.manual_seed(0)  # a weight draw whose confidences reach the threshold
        embeddings = random_prompt_embeddings(YOLOE(yaml_name), ["bed"], Path(folder) / "prompts.npz")
        config = DetectorConfig(
            backend="yoloe",
            conf_threshold=1e-5,
            max_detections=5,
            yoloe=YoloeConfig(random_weights_yaml=yaml_name, text_embeddings_path=embeddings),
        )
        core = DetectorCore(config, DETECTOR_BACKENDS.build(config))
        timing = _median_ms(
            lambda: core.detect(frame.rgb, frame.depth, frame.K, frame.T_map_cam, "bed", None, 0), repeats
        )
    return {
        "input": f"imgsz {config.yoloe.imgsz_px} (320x240 letterboxed to 640x480), 5 detections lifted",
        **timing,
    }

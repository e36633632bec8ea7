"""``sage bench memory``: keyframe integration rate, query latency at scale, and bytes per block.

Wall-clock and process CPU times are both reported: on a shared machine the CPU time is the steadier
figure (Open3D's integration may use several threads, which CPU time adds up).

* **integrate**: ``MemoryCore.integrate`` (TSDF fusion, sim segments, association, label votes) per
  keyframe of a generated home, seen from random navigable poses, at 320x240 and 640x480, at the
  simulator's default voxel (0.05 m) and the thesis's (10/512 m). Median milliseconds and keyframes
  per second. The keyframe gate is opened so that every frame is integrated. ``--revision`` picks the
  runs with negative evidence off (``integrate_*``), on (``integrate_*_revision``: the regions missed
  and removed) or both; with both, two memories take the same frames in turn, and
  ``revision_cpu_ms_paired_median`` is the median per-frame difference of their CPU times, the
  revision's own cost per keyframe.
* **query**: ``MemoryCore.query_embedding`` latency with 10k, 50k and 200k allocated blocks at the
  thesis resolution. The maps are synthesised: blocks tile a floor, each block holds one labelled
  surface layer (64 voxels), and regions are 4 x 4-block objects with embeddings drawn around a few
  category prototypes; a query is a prototype, so its top-k regions are real objects of 1,024 voxels.
* **frame compression**: bytes per 320x240 and 640x480 simulator frame for each codec pair of
  :mod:`sage.common.frame_compression` (for a memory on another machine), with encode and
  decode times. Rendered frames are flat-shaded and compress far better than camera images do.
* **bytes per block**: what one allocated block costs (int16 TSDF and uint16 weight, 4 B per voxel; the
  key; the semantic slots), ``stats().bytes_held`` divided by the blocks allocated (blocks in use,
  the regions and the keyframe poses), and the resident memory the process gained while building the
  map (it includes the block budget reserved at start), against the thesis's 6122 MB for 191,941
  allocated blocks (section 5.5).

``--backend NAME`` with a real backend (``fastsam_clip``) times instead, per keyframe at 320x240 and
640x480 on the CPU, the segmenter's masks, segment + embed (the whole backend) and the whole
integration (backend, TSDF fusion, association, label votes), with the real model shapes and random
weights: the timings hold, the segments do not (random weights propose few, arbitrary masks, and the
embedding cost grows with the number of segments, so ``segments_median`` is reported alongside).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from pathlib import Path
from typing import Any, Literal

import numpy as np

from sage.services.memory.config import THESIS_VOXEL_SIZE_M, MemoryConfig
from sage.services.memory.core import MemoryCore
from sage.services.memory.embedding import MEMORY_BACKENDS
from sage.services.memory.snapshot import MemoryState

THESIS_BYTES = 6122e6
THESIS_BLOCKS = 191_941
OBJECT_TILE_BLOCKS = 4
PROTOTYPES = 8


class _RandomText:
    """A stand-in text embedder for synthetic maps: fixed random unit vectors per string."""

    def __init__(self, dim: int = 384) -> None:
        self.dim = dim
        self._vectors: dict[str, np.ndarray] = {}

    def encode(self, texts: Any) -> np.ndarray:
        out = []
        for text in texts:
            if text not in self._vectors:
                seed = int.from_bytes(text.encode()[:8].ljust(8, b"\0"), "little")
                v = np.random.default_rng(seed).normal(size=self.dim)
                self._vectors[text] = (v / np.linalg.norm(v)).astype(np.float32)
            out.append(self._vectors[text])
        return np.stack(out)


def random_fastsam(path: Path, shape: Literal["tiny", "real"]) -> Path:
    """A randomly initialised FastSAM checkpoint at ``path``: a one-class YOLOv8-seg model, as FastSAM is.

    ``real`` has FastSAM-s's shape (YOLOv8s-seg, about 11.8 million parameters); ``tiny`` is YOLOv8n-seg.
    Built from ultralytics' model yaml offline and saved as a checkpoint that ``ultralytics.FastSAM``
    loads, so the backend's own loader runs.
    """
    from ultralytics import YOLO
    from ultralytics.nn.tasks import SegmentationModel

    yaml_name = "yolov8s-seg.yaml" if shape == "real" else "yolov8n-seg.yaml"
    holder: Any = YOLO(yaml_name)
    model: Any = SegmentationModel(yaml_name, nc=1, verbose=False)
    model.task, model.args = "segment", holder.model.args
    holder.model = model
    holder.save(path)
    return path


def random_clip(folder: Path, shape: Literal["tiny", "real"]) -> Path:
    """A randomly initialised ``CLIPModel`` with tokenizer and image processor, saved into ``folder``.

    ``real`` has openai/clip-vit-base-patch32's shape (``CLIPConfig()``: ViT-B/32 at 224 px, 12-layer
    text tower, 512-d space, about 151 million parameters; a WordPiece vocab of the same size stands in
    for CLIP's BPE); ``tiny`` is a two-layer model at 32 px for tests.
    """
    from transformers import BertTokenizer, CLIPConfig, CLIPImageProcessor, CLIPModel

    from sage.bench.perception import write_bert_vocab

    vocab_size, image_px = (49408, 224) if shape == "real" else (64, 32)
    tokenizer = BertTokenizer(str(write_bert_vocab(folder, vocab_size)))
    text = {"vocab_size": vocab_size, "eos_token_id": tokenizer.sep_token_id, "pad_token_id": 0}
    if shape == "real":
        config = CLIPConfig(text_config=text)
    else:
        small = {"hidden_size": 32, "intermediate_size": 37, "num_hidden_layers": 2, "num_attention_heads": 4}
        config = CLIPConfig(
            text_config={**text, **small, "max_position_embeddings": 32},
            vision_config={**small, "image_size": image_px, "patch_size": 8},
            projection_dim=16,
        )
    CLIPModel(config).eval().save_pretrained(folder)
    tokenizer.save_pretrained(folder)
    size = {"shortest_edge": image_px}
    CLIPImageProcessor(size=size, crop_size={"height": image_px, "width": image_px}).save_pretrained(folder)
    return folder


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=30, help="keyframes per integration measurement")
    parser.add_argument("--queries", type=int, default=20, help="queries per latency measurement")
    parser.add_argument(
        "--blocks",
        type=int,
        nargs="+",
        default=[10_000, 50_000, 200_000],
        help="allocated blocks of the query maps",
    )
    parser.add_argument("--scene-seed", type=int, default=0, help="generated home for the integration timing")
    parser.add_argument(
        "--backend",
        choices=MEMORY_BACKENDS.names(),
        default="sim",
        help="memory embedding backend; a real one runs its real model shapes with random weights on the "
        "CPU and times segment + embed + integrate per keyframe (default: sim, the whole benchmark)",
    )
    parser.add_argument(
        "--revision",
        choices=("off", "on", "both"),
        default="both",
        help="integration timings with negative evidence (memory revision.enabled) off, on or both "
        "(default: both, on the same frames)",
    )


def _median_ms(samples: list[float]) -> float:
    return round(1000.0 * statistics.median(samples), 2)


def _rss_bytes() -> int:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def _integrate(
    scene_seed: int, width: int, height: int, voxel_size_m: float, frames: int, revisions: tuple[bool, ...]
) -> dict[bool, dict[str, Any]]:
    """One memory per revision setting, fed the same frames in turn (so drift and load hit them alike);
    with both settings, the revision's own cost is the median per-frame difference of CPU time."""
    from sage.common.text_encoder import shared_text_encoder
    from sage.scenes.generator import generate_scene
    from sage.services.sim.config import CameraConfig, SimConfig
    from sage.services.sim.core import SimCore

    sim = SimCore(
        generate_scene(scene_seed), SimConfig(camera=CameraConfig(width_px=width, height_px=height)), seed=1
    )
    text = shared_text_encoder()
    cores = {}
    for revision in revisions:
        config = MemoryConfig.model_validate(
            {
                "tsdf": {"voxel_size_m": voxel_size_m, "block_count": 100_000},
                "keyframe": {"translation_m": 0.0, "rotation_deg": 0.0},
                "revision": {"enabled": revision},
            }
        )
        cores[revision] = MemoryCore(config, MEMORY_BACKENDS.build(config, text))
    observations = []
    for _ in range(frames + 1):
        sim.reset()
        observations.append(sim.render_rgbd())
    warm = observations[0]  # the first frame pays for embedding the categories
    for core in cores.values():
        core.integrate(warm.rgb, warm.depth, warm.K, warm.T_map_cam, 0.0, warm.truth())
    wall: dict[bool, list[float]] = {r: [] for r in revisions}
    cpu: dict[bool, list[float]] = {r: [] for r in revisions}
    missed = removed = 0
    for i, obs in enumerate(observations[1:], start=1):
        for revision, core in cores.items():
            start, start_cpu = time.perf_counter(), time.process_time()
            result = core.integrate(obs.rgb, obs.depth, obs.K, obs.T_map_cam, float(i), obs.truth())
            wall[revision].append(time.perf_counter() - start)
            cpu[revision].append(time.process_time() - start_cpu)
            missed, removed = missed + result.regions_missed, removed + result.regions_removed
    out = {}
    for revision, core in cores.items():
        ms = _median_ms(wall[revision])
        out[revision] = {
            "median_ms": ms,
            "median_cpu_ms": _median_ms(cpu[revision]),
            "keyframes_per_s": round(1000.0 / ms, 1),
            "blocks": core.stats().blocks_used,
            "regions": core.stats().regions,
        }
    if True in cores:
        out[True] |= {"regions_missed": missed, "regions_removed": removed}
    if len(cores) == 2:
        extra = [on - off for on, off in zip(cpu[True], cpu[False], strict=True)]
        out[True]["revision_cpu_ms_paired_median"] = _median_ms(extra)
    return out


def _compression(scene_seed: int, width: int, height: int, frames: int) -> dict[str, Any]:
    from sage.common.frame_compression import DepthCodec, RgbCodec, compress_frame, decompress_frame
    from sage.scenes.generator import generate_scene
    from sage.services.sim.config import CameraConfig, SimConfig
    from sage.services.sim.core import SimCore

    sim = SimCore(
        generate_scene(scene_seed), SimConfig(camera=CameraConfig(width_px=width, height_px=height)), seed=1
    )
    samples: dict[str, list[tuple[int, float, float]]] = {}
    codecs: tuple[tuple[RgbCodec, DepthCodec], ...] = (("png", "zlib"), ("png", "png"), ("jpeg", "zlib"))
    for _ in range(frames):
        sim.reset()
        obs = sim.render_rgbd()
        for rgb_codec, depth_codec in codecs:
            start = time.perf_counter()
            frame = compress_frame(obs.rgb, obs.depth, rgb_codec, depth_codec, jpeg_quality=90)
            encoded = time.perf_counter()
            decompress_frame(frame)
            decoded = time.perf_counter()
            samples.setdefault(f"{rgb_codec}+{depth_codec}", []).append(
                (frame.bytes_total, encoded - start, decoded - encoded)
            )
    raw = width * height * 7
    return {
        name: {
            "bytes_per_frame": int(statistics.median(s[0] for s in rows)),
            "ratio": round(raw / statistics.median(s[0] for s in rows), 1),
            "encode_ms": _median_ms([s[1] for s in rows]),
            "decode_ms": _median_ms([s[2] for s in rows]),
        }
        for name, rows in samples.items()
    } | {"raw_bytes_per_frame": raw}


def synthetic_state(blocks: int, voxel_size_m: float, seed: int = 0) -> MemoryState:
    """A map of ``blocks`` floor blocks, one labelled voxel layer each, regions of 4 x 4 blocks."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(blocks)))
    index = np.arange(blocks)
    keys = np.stack([index % side, index // side, np.zeros(blocks, np.int64)], axis=1).astype(np.int32)
    tiles_x = -(-side // OBJECT_TILE_BLOCKS)
    region = (keys[:, 1] // OBJECT_TILE_BLOCKS) * tiles_x + keys[:, 0] // OBJECT_TILE_BLOCKS + 1
    n_regions = int(region.max())
    res, slots = 8, 64
    tsdf = np.ones((blocks, res**3), np.float32)
    tsdf[:, :slots] = 0.0  # the z = 0 layer of each block is the surface
    weight = np.zeros((blocks, res**3), np.float32)
    weight[:, : 2 * slots] = 1.0
    prototypes = _RandomText().encode([f"category {k}" for k in range(PROTOTYPES)])
    embeddings = prototypes[rng.integers(0, PROTOTYPES, n_regions)] + 0.3 * rng.normal(
        size=(n_regions, 384)
    ) / np.sqrt(384)
    return MemoryState(
        voxel_size_m=voxel_size_m,
        block_resolution=res,
        slots_per_block=slots,
        embedding_dim=384,
        block_keys=keys,
        tsdf=tsdf,
        weight=weight,
        slot_local=np.tile(np.arange(slots, dtype=np.uint16), (blocks, 1)),
        slot_label=np.repeat(region[:, None], slots, axis=1).astype(np.int32),
        slot_confidence=np.ones((blocks, slots), np.float16),
        region_embeddings=(embeddings / np.linalg.norm(embeddings, axis=1, keepdims=True)).astype(np.float32),
        region_weight=np.ones(n_regions),
        region_support=np.ones(n_regions, np.int64),
        keyframe_poses=np.zeros((0, 4, 4)),
    )


def _query(blocks: int, queries: int) -> dict[str, Any]:
    text = _RandomText()
    config = MemoryConfig.model_validate(
        {"tsdf": {"voxel_size_m": THESIS_VOXEL_SIZE_M, "block_count": blocks}}
    )
    rss_before = _rss_bytes()
    core = MemoryCore(config, MEMORY_BACKENDS.build(config, text))
    state = synthetic_state(blocks, THESIS_VOXEL_SIZE_M)
    core.import_state(state)
    del state
    rss_after = _rss_bytes()
    prompts = text.encode([f"category {k % PROTOTYPES}" for k in range(queries)])
    core.query_embedding(prompts[0], 10)
    wall, cpu, nodes, points = [], [], [], []
    for embedding in prompts:
        start, start_cpu = time.perf_counter(), time.process_time()
        result = core.query_embedding(embedding, 10)
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
        nodes.append(len(result.nodes))
        points.append(sum(n.n_points for n in result.nodes))
    stats = core.stats()
    return {
        "median_ms": _median_ms(wall),
        "median_cpu_ms": _median_ms(cpu),
        "max_ms": round(1000.0 * max(wall), 2),
        "nodes_median": statistics.median(nodes),
        "points_in_nodes_median": statistics.median(points),
        "regions": stats.regions,
        "bytes_per_block": stats.bytes_per_block,
        "bytes_held_per_allocated_block": round(stats.bytes_held / stats.blocks_used, 1),
        "rss_gained_per_allocated_block": round((rss_after - rss_before) / blocks, 1),
    }


def random_real_models(backend: str, folder: Path) -> dict[str, Any]:
    """The ``MemoryConfig`` section of a real backend with random weights of its real shapes in ``folder``."""
    if backend != "fastsam_clip":
        raise ValueError(f"no random models for memory backend {backend!r}")
    (folder / "clip").mkdir()
    return {
        "segmenter_path": str(random_fastsam(folder / "fastsam-s.pt", "real")),
        "clip_model_path": str(random_clip(folder / "clip", "real")),
        "torch_device": "cpu",
        "conf_threshold": 0.001,  # random weights score about 0.01: let their masks through
    }


def _real_keyframes(
    backend_name: str, models: dict[str, Any], scene_seed: int, width: int, height: int, frames: int
) -> dict[str, Any]:
    """Per keyframe: the segmenter's masks, segment + embed (the backend), and the whole integration."""
    from sage.scenes.generator import generate_scene
    from sage.services.sim.config import CameraConfig, SimConfig
    from sage.services.sim.core import SimCore

    sim = SimCore(
        generate_scene(scene_seed), SimConfig(camera=CameraConfig(width_px=width, height_px=height)), seed=1
    )
    config = MemoryConfig.model_validate(
        {
            "backend": backend_name,
            backend_name: models | {"imgsz_px": width},
            "tsdf": {"block_count": 100_000},
            "keyframe": {"translation_m": 0.0, "rotation_deg": 0.0},
        }
    )
    backend: Any = MEMORY_BACKENDS.build(config, _RandomText())
    core = MemoryCore(config, backend)
    observations = []
    for _ in range(frames + 1):
        sim.reset()
        observations.append(sim.render_rgbd())
    warm = observations[0]
    core.integrate(warm.rgb, warm.depth, warm.K, warm.T_map_cam, 0.0)
    masks, embed, fusion, total, cpu, segments = [], [], [], [], [], []
    for i, obs in enumerate(observations[1:], start=1):
        start = time.perf_counter()
        backend.masks(obs.rgb)
        masked = time.perf_counter()
        count = backend.segment(obs.rgb, obs.depth, obs.K, None).count
        segmented = time.perf_counter()
        start_cpu = time.process_time()
        core.integrate(obs.rgb, obs.depth, obs.K, obs.T_map_cam, float(i))
        done = time.perf_counter()
        cpu.append(time.process_time() - start_cpu)
        masks.append(masked - start)
        embed.append((segmented - masked) - (masked - start))  # segment = masks + crops + CLIP
        fusion.append((done - segmented) - (segmented - masked))  # integrate = segment + the rest
        total.append(done - segmented)
        segments.append(count)
    stats = core.stats()
    return {
        "segmenter_imgsz_px": width,
        "segments_median": statistics.median(segments),
        "masks_median_ms": _median_ms(masks),
        "embed_median_ms": _median_ms(embed),
        "embed_per_segment_median_ms": _median_ms(
            [e / max(n, 1) for e, n in zip(embed, segments, strict=True)]
        ),
        "fusion_median_ms": _median_ms(fusion),
        "integrate_median_ms": _median_ms(total),
        "integrate_median_cpu_ms": _median_ms(cpu),
        "keyframes_per_s": round(1000.0 / _median_ms(total), 2),
        "blocks": stats.blocks_used,
        "bytes_per_block": stats.bytes_per_block,
    }


def _run_real_backend(args: argparse.Namespace, machine: dict[str, Any]) -> dict[str, Any]:
    import contextlib
    import sys
    import tempfile

    import torch

    results: dict[str, Any] = {
        "machine": machine | {"torch_threads": torch.get_num_threads()},
        "backend": args.backend,
        "weights": "random, real shapes (FastSAM-s: YOLOv8s-seg one class; CLIP ViT-B/32): timings only, "
        "no recognition",
    }
    # ultralytics prints its settings banner and notices on stdout, which must stay pure JSON
    with tempfile.TemporaryDirectory() as folder, contextlib.redirect_stdout(sys.stderr):
        os.environ.setdefault("YOLO_CONFIG_DIR", folder)
        torch.manual_seed(0)
        models = random_real_models(args.backend, Path(folder))
        for width, height in ((320, 240), (640, 480)):
            results[f"keyframe_{width}x{height}"] = _real_keyframes(
                args.backend, models, args.scene_seed, width, height, args.frames
            )
    return results


def run(args: argparse.Namespace) -> dict[str, Any]:
    import open3d as o3d

    machine = {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "cpus_usable": len(os.sched_getaffinity(0)),
        "open3d": o3d.__version__,
        "device": "CPU:0",
    }
    if args.backend != "sim":
        return _run_real_backend(args, machine)
    results: dict[str, Any] = {"machine": machine}
    revisions = {"off": (False,), "on": (True,), "both": (False, True)}[args.revision]
    for voxel, label in ((0.05, "voxel_0.05m"), (THESIS_VOXEL_SIZE_M, "voxel_thesis")):
        for width, height in ((320, 240), (640, 480)):
            runs = _integrate(args.scene_seed, width, height, voxel, args.frames, revisions)
            for revision, figures in runs.items():
                results[f"integrate_{width}x{height}_{label}" + ("_revision" if revision else "")] = figures
    for width, height in ((320, 240), (640, 480)):
        results[f"compression_{width}x{height}"] = _compression(args.scene_seed, width, height, args.frames)
    for blocks in args.blocks:
        results[f"query_{blocks}_blocks"] = _query(blocks, args.queries)
    thesis_per_block = THESIS_BYTES / THESIS_BLOCKS
    largest = results[f"query_{max(args.blocks)}_blocks"]
    results["memory_per_block"] = {
        "thesis_bytes_per_block": round(thesis_per_block, 1),
        "bytes_per_block": largest["bytes_per_block"],
        "ratio_to_thesis": round(largest["bytes_per_block"] / thesis_per_block, 4),
        "held_ratio_to_thesis": round(largest["bytes_held_per_allocated_block"] / thesis_per_block, 4),
    }
    results["targets_met"] = {
        "bytes_per_block<=thesis/10": largest["bytes_per_block"] <= thesis_per_block / 10.0,
        "bytes_per_block<=3200": largest["bytes_per_block"] <= 3200,
        "query_ms<100_at_200k_blocks": results.get("query_200000_blocks", {}).get("median_ms", float("inf"))
        < 100.0,
    }
    return results

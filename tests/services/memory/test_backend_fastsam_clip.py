"""The ``fastsam_clip`` memory backend on tiny randomly initialised models built offline.

A FastSAM checkpoint (a one-class YOLOv8-seg model from ultralytics' yaml) and a two-layer
``CLIPModel`` with its tokenizer and image processor are saved to disk and loaded through the
backend's own loaders, so the whole real code path runs: segmentation from RGB alone, masked-crop
embeddings, prompts through CLIP's text tower, the memory core and the memory service over Zenoh.
With random weights the segments and similarities are meaningless; the tests check the plumbing,
the spaces and the contracts, not recognition.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

os.environ.setdefault("YOLO_CONFIG_DIR", tempfile.mkdtemp(prefix="sage-yolo-config-"))

import numpy as np
import pytest
import torch

from sage.bench.memory import random_clip, random_fastsam
from sage.common.exit_codes import ExitCode
from sage.common.model_files import MissingModelError
from sage.common.schemas import (
    Ack,
    CameraIntrinsics,
    Empty,
    Header,
    MemoryQuery,
    MemoryReply,
    MemorySnapshot,
    MemoryStats,
    Pose,
    RGBDFrame,
    SimTruthMsg,
)
from sage.common.sim_truth import SimTruth
from sage.common.transport import Transport
from sage.services.memory.adapter import MemoryService, MemoryServiceConfig
from sage.services.memory.backend_fastsam_clip import FastsamClipBackend
from sage.services.memory.config import MemoryConfig
from sage.services.memory.core import MemoryCore
from sage.services.memory.embedding import MEMORY_BACKENDS, SegmentSet

from .conftest import SyntheticRoom, survey_poses

pytestmark = pytest.mark.slow  # imports ultralytics and transformers and builds two models: about 10 s

WIDTH, HEIGHT = 320, 240
K = SyntheticRoom.intrinsics(WIDTH, HEIGHT)


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    torch.manual_seed(0)
    folder = tmp_path_factory.mktemp("memory-models")
    (folder / "clip").mkdir()
    return {
        "segmenter_path": str(random_fastsam(folder / "fastsam-tiny.pt", "tiny")),
        "clip_model_path": str(random_clip(folder / "clip", "tiny")),
        "imgsz_px": "320",
        "conf_threshold": "0.001",  # random weights score about 0.01
    }


def _config(models: dict[str, str], **extra: Any) -> dict[str, Any]:
    return {"backend": "fastsam_clip", "fastsam_clip": models, "tsdf": {"block_count": 5_000}, **extra}


@pytest.fixture(scope="module")
def backend(models: dict[str, str]) -> FastsamClipBackend:
    built = MEMORY_BACKENDS.build(MemoryConfig.model_validate(_config(models)), None)  # type: ignore[arg-type]
    assert isinstance(built, FastsamClipBackend)
    return built


@pytest.fixture(scope="module")
def views(room: SyntheticRoom) -> list[tuple[np.ndarray, np.ndarray, SimTruth, np.ndarray]]:
    return [(*room.render(T, K, WIDTH, HEIGHT), T) for T in survey_poses()[:6]]


def test_segments_come_from_rgb_alone(backend: FastsamClipBackend, views: list[Any]) -> None:
    rgb, depth, _, _ = views[0]
    segments = backend.segment(rgb, depth, K, None)
    assert isinstance(segments, SegmentSet)
    assert segments.segment_ids.shape == (HEIGHT, WIDTH) and segments.count > 0
    assert segments.embeddings.shape == (segments.count, backend.embedding_dim)
    assert np.bincount(segments.segment_ids.ravel())[1:].min() >= 50  # min_segment_px
    # the same pixels without depth give the same segments: depth and truth play no part
    again = backend.segment(rgb, np.zeros_like(depth), K, None)
    np.testing.assert_array_equal(again.segment_ids, segments.segment_ids)
    np.testing.assert_allclose(again.embeddings, segments.embeddings, atol=1e-6)
    assert backend.reads_truth is False


def test_crop_and_text_embeddings_are_clips_own_space(backend: FastsamClipBackend, views: list[Any]) -> None:
    """Crop and prompt embeddings give CLIP's own forward logits (logit_scale times their cosine)."""
    rgb = views[1][0]
    segments = backend.segment(rgb, views[1][1], K, None)
    prompts = ["bed", "chair"]
    crops = [backend._masked_crop(rgb, segments.segment_ids == k) for k in range(1, segments.count + 1)]
    pixels = backend._image_processor(images=crops, input_data_format="channels_last", return_tensors="pt")
    tokens = backend.text_encoder._tokenizer(prompts, padding=True, return_tensors="pt")
    model = backend._clip
    with torch.inference_mode():
        reference = model(pixel_values=pixels["pixel_values"], **tokens).logits_per_image.numpy()
    ours = model.logit_scale.exp().item() * segments.embeddings @ backend.text_encoder.encode(prompts).T
    np.testing.assert_allclose(ours, reference, rtol=1e-4, atol=1e-4)


def test_the_memory_queries_in_the_backends_text_space_and_never_sees_truth(
    models: dict[str, str], views: list[Any]
) -> None:
    seen: list[object] = []

    class Recording(FastsamClipBackend):
        def segment(self, rgb: np.ndarray, depth_m: np.ndarray, K: np.ndarray, truth: Any) -> SegmentSet:
            seen.append(truth)
            return super().segment(rgb, depth_m, K, truth)

    config = MemoryConfig.model_validate(_config(models))
    backend = Recording.from_config(config.fastsam_clip)
    core = MemoryCore(config, backend)
    for i, (rgb, depth, truth, T) in enumerate(views):
        core.integrate(rgb, depth, K, T, float(i), truth)  # the runner hands the truth in; it stops here
    assert seen and all(t is None for t in seen)
    stats = core.stats()
    assert stats.keyframes_integrated == len(views) and stats.regions > 0
    result = core.query("a chair", top_k=3)
    prompt = backend.text_encoder.encode(["a chair"])[0]
    assert result.regions.size > 0
    expected = (core.export_state().region_embeddings @ prompt)[result.regions - 1]
    np.testing.assert_allclose(result.similarities, expected, atol=1e-5)
    np.testing.assert_array_equal(core.query_embedding(prompt, 3).regions, result.regions)


def test_missing_or_wrong_models_are_one_line_errors(models: dict[str, str], tmp_path: Path) -> None:
    not_a_checkpoint = tmp_path / "FastSAM-s.pt"
    not_a_checkpoint.write_bytes(b"not a checkpoint")
    cases = [
        ({"segmenter_path": None}, "no FastSAM checkpoint configured.*FastSAM-s.pt"),
        ({"segmenter_path": str(tmp_path / "absent.pt")}, "absent.pt not found"),
        ({"segmenter_path": str(not_a_checkpoint)}, "is not a FastSAM checkpoint"),
        ({"clip_model_path": str(tmp_path / "absent")}, "CLIP folder .* not found.*`hf download openai/"),
        ({"clip_model_path": str(tmp_path)}, "CLIP model .* not available.*`hf download"),
    ]
    for change, message in cases:
        config = MemoryConfig.model_validate(_config({**models, **change}))
        with pytest.raises(MissingModelError, match=message) as caught:
            MEMORY_BACKENDS.build(config, None)  # type: ignore[arg-type]
        assert "\n" not in str(caught.value) and caught.value.exit_code == ExitCode.MISSING_MODEL


def test_a_service_with_a_missing_model_prints_one_line_and_exits_with_its_code(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "sage", "run", "memory", "--set", "backend=fastsam_clip",
         "--set", f"fastsam_clip.segmenter_path={tmp_path / 'FastSAM-s.pt'}"],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert done.returncode == ExitCode.MISSING_MODEL, done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("sage: error:")]
    assert len(errors) == 1 and "FastSAM-s.pt not found" in errors[0]
    assert "Traceback" not in done.stderr


@pytest.fixture
def service(
    models: dict[str, str], tmp_path: Path, endpoint: str, service_runner: Callable[..., Any]
) -> Iterator[Transport]:
    config = MemoryServiceConfig.model_validate(
        _config(
            models,
            instance="mem-clip",
            metrics_host="127.0.0.1",
            integrate_rate_hz=20.0,
            zenoh={"listen": [endpoint]},
            snapshot={"directory": str(tmp_path / "snaps")},
        )
    )
    with service_runner(MemoryService(config), endpoint) as transport:
        yield transport


def test_the_memory_service_runs_on_the_real_backend_over_zenoh(service: Transport, views: list[Any]) -> None:
    publish = service.publisher("sensors/rgbd")
    for k, (rgb, depth, truth, T) in enumerate(views, start=1):
        publish(
            RGBDFrame(
                header=Header(seq=k, stamp_s=float(k)),
                intrinsics=CameraIntrinsics.from_K(K, WIDTH, HEIGHT),
                camera_pose=Pose.from_matrix(T),
                rgb=rgb,
                depth=depth,
                truth=SimTruthMsg(
                    instance_ids=truth.instance_ids, categories=truth.categories, room_type=truth.room_type
                ),
            )
        )
        time.sleep(0.3)
    deadline = time.monotonic() + 60
    stats = service.call("memory/stats", Empty(), MemoryStats)
    while stats.keyframes_integrated < 3 and time.monotonic() < deadline:
        time.sleep(0.5)
        stats = service.call("memory/stats", Empty(), MemoryStats)
    assert stats.keyframes_integrated >= 3 and stats.blocks_used > 0 and stats.regions > 0
    query = MemoryQuery(prompt="a bed", top_k=5, with_points=True)
    before = service.call("memory/query", query, MemoryReply)
    assert all(0.0 <= n.score <= 1.0 and n.source == "memory" for n in before.nodes)
    assert service.call("memory/save", MemorySnapshot(), Ack).ok
    assert service.call("memory/clear", Empty(), Ack).ok
    assert service.call("memory/stats", Empty(), MemoryStats).blocks_used == 0
    assert service.call("memory/load", MemorySnapshot(), Ack).ok
    after = service.call("memory/query", query, MemoryReply)
    assert [n.position for n in after.nodes] == [n.position for n in before.nodes]
    assert service.call("memory/stats", Empty(), MemoryStats).regions == stats.regions

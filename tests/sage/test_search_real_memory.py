"""One whole synchronous search with the memory on the real ``fastsam_clip`` backend (tiny random models).

Perception stays on the sim sensor models; the memory maps from RGB and depth alone, with the
simulator's truth withheld (the runner hands it to every stage and the memory core stops it before
the backend). With random weights the memory's nodes are meaningless: the test checks that the
pipeline runs end to end on the real backend, not what it finds.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

os.environ.setdefault("YOLO_CONFIG_DIR", tempfile.mkdtemp(prefix="sage-yolo-config-"))

import numpy as np
import pytest
import torch

from sage.bench.memory import random_clip, random_fastsam
from sage.common.sim_truth import SimTruth
from sage.runner import SyncRunner
from sage.scenes.generator import generate_scene
from sage.services.memory.backend_fastsam_clip import FastsamClipBackend
from sage.services.memory.embedding import SegmentSet
from sage.stack import StackConfig, build_cores

pytestmark = pytest.mark.slow  # builds two models and runs 20 s of sim time: about 30 s


def test_a_search_runs_with_the_memory_on_the_real_backend_and_no_truth(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    torch.manual_seed(0)
    (tmp_path / "clip").mkdir()
    models = {
        "segmenter_path": str(random_fastsam(tmp_path / "fastsam-tiny.pt", "tiny")),
        "clip_model_path": str(random_clip(tmp_path / "clip", "tiny")),
        "imgsz_px": 320,
        "conf_threshold": 0.001,
    }
    truths: list[object] = []
    segment = FastsamClipBackend.segment

    def recording(
        self: FastsamClipBackend, rgb: np.ndarray, depth: np.ndarray, K: np.ndarray, truth: SimTruth | None
    ) -> SegmentSet:
        truths.append(truth)
        return segment(self, rgb, depth, K, truth)

    monkeypatch.setattr(FastsamClipBackend, "segment", recording)
    config = StackConfig.model_validate({"memory": {"backend": "fastsam_clip", "fastsam_clip": models}})
    cores = build_cores(config, generate_scene(1), seed=0)
    assert cores.memory.stats().regions == 0
    run = SyncRunner(cores).run_query("bed", time_limit_s=20.0)
    assert run.record.settled
    stats = cores.memory.stats()
    assert stats.keyframes_integrated >= 2 and stats.regions > 0 and stats.blocks_used > 0
    assert truths and all(t is None for t in truths)
    reply = cores.memory.query("bed", top_k=5)
    assert reply.regions.size > 0  # answered in CLIP's text space (meaningless with random weights)

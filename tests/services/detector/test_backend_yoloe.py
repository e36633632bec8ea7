"""The YOLO-E backend on ``YOLOE("yoloe-11s-seg.yaml")`` (random weights, built offline) at 640 px.

Random weights detect nothing meaningful, so a very low threshold makes them produce detections; the
tests check the code path, the shapes and the ranges, and the prompt-embedding rules.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sage.bench.perception import SyntheticObject, random_prompt_embeddings, synthetic_frame
from sage.common.model_files import MissingModelError
from sage.services.detector.backend_yoloe import YoloeDetectorBackend, load_prompt_embeddings
from sage.services.detector.config import DetectorConfig, YoloeConfig
from sage.services.detector.core import DETECTOR_BACKENDS, DetectorCore
from sage.services.detector.overlay import overlay

YAML = "yoloe-11s-seg.yaml"

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def embeddings_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from ultralytics import YOLOE

    folder = tmp_path_factory.mktemp("yoloe")
    return random_prompt_embeddings(YOLOE(YAML), ["chair", "Sofa", "a door"], folder / "prompts.npz")


@pytest.fixture(scope="module")
def core(embeddings_file: Path) -> DetectorCore:
    import torch

    torch.manual_seed(0)  # random weights: some draws put every confidence below any threshold
    config = DetectorConfig(
        backend="yoloe",
        conf_threshold=1e-5,
        max_detections=20,
        yoloe=YoloeConfig(random_weights_yaml=YAML, text_embeddings_path=embeddings_file),
    )
    return DetectorCore(config, DETECTOR_BACKENDS.build(config))


def test_random_yoloe_runs_through_the_backend_at_640(core: DetectorCore) -> None:
    frame = synthetic_frame([SyntheticObject(1, "chair", (100, 200), (100, 220), 2.0)])
    rgb = np.random.default_rng(0).integers(0, 256, size=frame.rgb.shape, dtype=np.uint8)
    result = core.detect(rgb, frame.depth, frame.K, frame.T_map_cam, "chair", None, 0)
    detections = result.detections
    n = len(detections)
    assert 0 < n <= 20
    assert detections.boxes.shape == (n, 4) and detections.boxes.dtype == np.float32
    assert detections.masks.shape == (n, 240, 320) and detections.masks.dtype == np.bool_
    assert np.all((detections.scores >= 1e-5) & (detections.scores <= 1.0))
    assert np.all(np.diff(detections.scores) <= 0)
    assert np.all(detections.boxes[:, :2] >= -1) and np.all(detections.boxes[:, 2] <= 321)
    assert detections.labels == ("chair",) * n
    assert detections.truth_ids is None
    for node in result.nodes:
        assert 1 <= node.instance_id <= n
        assert node.centroid.shape == (3,) and np.isfinite(node.centroid).all()
        assert node.n_points >= core.config.min_cluster_points
    picture = overlay(rgb, result)
    assert picture.shape == rgb.shape and picture.dtype == np.uint8


def test_prompts_are_looked_up_case_insensitively_and_switching_works(core: DetectorCore) -> None:
    frame = synthetic_frame([])
    for prompt in ("sofa", " a  DOOR ", "chair"):
        core.detect(frame.rgb, frame.depth, frame.K, frame.T_map_cam, prompt, None, 0)
    backend = core.backend
    assert isinstance(backend, YoloeDetectorBackend)
    assert backend.known_prompts == ["a door", "chair", "sofa"]
    assert backend.device == "cpu"


def test_a_prompt_without_an_embedding_is_refused_with_a_way_out(core: DetectorCore) -> None:
    frame = synthetic_frame([])
    with pytest.raises(
        ValueError, match=r"no YOLO-E text embedding for prompt 'toilet'.*save_prompt_embeddings"
    ):
        core.detect(frame.rgb, frame.depth, frame.K, frame.T_map_cam, "toilet", None, 0)


def test_embeddings_for_another_checkpoint_are_refused(embeddings_file: Path) -> None:
    with pytest.raises(
        ValueError, match="holds embeddings for checkpoint 'yoloe-11s', but the detector runs 'yoloe-11l'"
    ):
        load_prompt_embeddings(embeddings_file, "yoloe-11l", 512)
    with pytest.raises(ValueError, match=r"embeddings must have shape \(1, n, 256\)"):
        load_prompt_embeddings(embeddings_file, "yoloe-11s", 256)


def test_a_foreign_npz_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "other.npz"
    np.savez(path, vectors=np.zeros((3, 512), np.float32))
    with pytest.raises(ValueError, match="must hold exactly"):
        load_prompt_embeddings(path, "yoloe-11s", 512)


def test_missing_weights_say_how_to_provide_them(tmp_path: Path) -> None:
    with pytest.raises(MissingModelError, match=r"are not configured.*detector\.yoloe\.weights_path"):
        DETECTOR_BACKENDS.build(DetectorConfig(backend="yoloe"))
    config = DetectorConfig(backend="yoloe", yoloe=YoloeConfig(weights_path=tmp_path / "yoloe-11s-seg.pt"))
    with pytest.raises(MissingModelError, match=r"not found at .*yoloe-11s-seg\.pt"):
        DETECTOR_BACKENDS.build(config)


def test_a_text_model_without_ultralytics_clip_is_refused(tmp_path: Path) -> None:
    import importlib.util

    if importlib.util.find_spec("clip") is not None:
        pytest.skip("ultralytics' CLIP package is installed here")
    text_model = tmp_path / "mobileclip_blt.ts"
    text_model.write_bytes(b"placeholder")
    config = DetectorConfig(
        backend="yoloe", yoloe=YoloeConfig(random_weights_yaml=YAML, text_model_path=text_model)
    )
    with pytest.raises(RuntimeError, match="needs ultralytics' CLIP tokenizer package"):
        DETECTOR_BACKENDS.build(config)

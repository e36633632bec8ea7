"""DetectorCore: frame and prompt validation, the backend contract, lifting wiring and the registry."""

from __future__ import annotations

import numpy as np
import pytest

from sage.bench.perception import SyntheticFrame, SyntheticObject, synthetic_frame
from sage.common.sim_truth import SimTruth
from sage.services.detector.config import DetectorConfig
from sage.services.detector.core import DETECTOR_BACKENDS, Detections2D, DetectorCore


class MaskBackend:
    """Reports the truth's instance 1 as a detection with a fixed score, so tests see only the core."""

    def __init__(self, score: float = 0.7, broken: bool = False) -> None:
        self.score = score
        self.broken = broken
        self.calls = 0

    @property
    def device(self) -> str:
        return "cpu"

    def detect(
        self, rgb: np.ndarray, depth: np.ndarray, prompt: str, truth: SimTruth | None, seq: int
    ) -> Detections2D:
        self.calls += 1
        assert truth is not None
        mask = truth.instance_ids == 1
        rows, cols = np.nonzero(mask)
        box = np.array([[cols.min(), rows.min(), cols.max() + 1, rows.max() + 1]], dtype=np.float32)
        return Detections2D(
            boxes=box if not self.broken else box[:, :3],
            scores=np.array([self.score], dtype=np.float32),
            masks=mask[None],
            labels=(prompt,),
        )


@pytest.fixture
def frame() -> SyntheticFrame:
    return synthetic_frame([SyntheticObject(1, "chair", (130, 190), (200, 240), 2.0)], "living room")


@pytest.fixture
def core() -> DetectorCore:
    return DetectorCore(DetectorConfig(), MaskBackend())


def test_a_detection_becomes_one_node_at_the_objects_position(
    core: DetectorCore, frame: SyntheticFrame
) -> None:
    result = core.detect(frame.rgb, frame.depth, frame.K, frame.T_map_cam, "chair", frame.truth, seq=3)
    assert len(result.detections) == 1
    (node,) = result.nodes
    assert node.instance_id == 1
    assert node.confidence == pytest.approx(0.7)
    assert node.n_points == 60 * 40
    # the synthetic camera looks along +x from 0.88 m: the box is 2 m ahead, right of and below centre
    assert node.centroid[0] == pytest.approx(2.0, abs=1e-6)
    assert node.centroid[1] < 0 and node.centroid[2] < 0.88


def test_no_valid_depth_under_a_mask_gives_a_detection_but_no_node(
    core: DetectorCore, frame: SyntheticFrame
) -> None:
    depth = frame.depth.copy()
    depth[frame.truth.instance_ids == 1] = np.nan
    result = core.detect(frame.rgb, depth, frame.K, frame.T_map_cam, "chair", frame.truth)
    assert len(result.detections) == 1
    assert result.nodes == ()


def test_uint16_millimetre_depth_gives_the_nodes_of_metric_depth(
    core: DetectorCore, frame: SyntheticFrame
) -> None:
    millimetres = np.round(frame.depth * 1000).astype(np.uint16)  # the synthetic depths are whole mm
    metric = core.detect(frame.rgb, frame.depth, frame.K, frame.T_map_cam, "chair", frame.truth)
    (node,) = core.detect(frame.rgb, millimetres, frame.K, frame.T_map_cam, "chair", frame.truth).nodes
    np.testing.assert_array_equal(node.centroid, metric.nodes[0].centroid)
    assert node.n_points == metric.nodes[0].n_points


def test_a_frame_without_any_depth_return_is_valid_and_gives_no_node(
    core: DetectorCore, frame: SyntheticFrame
) -> None:
    no_return = np.full_like(frame.depth, np.nan)
    result = core.detect(frame.rgb, no_return, frame.K, frame.T_map_cam, "chair", frame.truth)
    assert len(result.detections) == 1 and result.nodes == ()


def bad_frames(frame: SyntheticFrame) -> list[tuple[dict[str, object], str]]:
    T_reflect = frame.T_map_cam.copy()
    T_reflect[:3, 0] *= -1
    T_scaled = frame.T_map_cam.copy()
    T_scaled[:3, :3] *= 1.1
    T_row = frame.T_map_cam.copy()
    T_row[3, 0] = 1.0
    K_skew = frame.K.copy()
    K_skew[0, 1] = 0.5
    negative = frame.depth.copy()
    negative[0, :3] = -1.0
    return [
        ({"rgb": frame.rgb.astype(np.float32)}, "rgb must have dtype uint8, got float32"),
        ({"rgb": frame.rgb[..., :2]}, "rgb must have shape NxNx3, got 240x320x2"),
        ({"rgb": frame.rgb[:10]}, "rgb is 320x10 but depth is 320x240"),
        (
            {"rgb": frame.rgb[:10], "depth": frame.depth[:10]},
            r"the depth image is 320x10 px; each side must be 16\.\.8192 px",
        ),
        (
            {"depth": frame.depth.astype(np.float64)},
            r"depth must be a float32 \(metres\) or uint16 .* got float64",
        ),
        ({"depth": frame.depth[:100]}, "rgb is 320x240 but depth is 320x100"),
        ({"depth": negative}, "depth has 3 negative values"),
        ({"K": frame.K[:2]}, "K must have shape 3x3, got 2x3"),
        ({"K": frame.K.astype(np.float32)}, "K must have dtype float64, got float32"),
        ({"K": K_skew}, r"K must be a pinhole matrix"),
        ({"T_map_cam": T_reflect}, r"rotation block has determinant -1; a rotation has determinant \+1"),
        ({"T_map_cam": T_scaled}, "rotation block is not orthonormal"),
        ({"T_map_cam": T_row}, r"last row must be \[0, 0, 0, 1\]"),
        ({"T_map_cam": np.full((4, 4), np.nan)}, "T_map_cam must be finite"),
        ({"prompt": ""}, "prompt is empty"),
        ({"prompt": "  \t"}, "prompt is empty"),
        ({"prompt": "chair " * 50}, "prompt is 299 characters long; the limit is 256"),
        ({"prompt": None}, "prompt must be a string, got NoneType"),
        ({"truth": SimTruth(np.zeros((5, 5), np.int32))}, r"truth.instance_ids has shape \(5, 5\)"),
        ({"seq": -1}, "seq must be a non-negative integer, got -1"),
        ({"seq": 1.5}, "seq must be a non-negative integer, got 1.5"),
    ]


def test_malformed_frames_and_prompts_are_rejected_before_the_backend(frame: SyntheticFrame) -> None:
    backend = MaskBackend()
    core = DetectorCore(DetectorConfig(), backend)
    good = {
        "rgb": frame.rgb,
        "depth": frame.depth,
        "K": frame.K,
        "T_map_cam": frame.T_map_cam,
        "prompt": "chair",
        "truth": frame.truth,
        "seq": 0,
    }
    for change, message in bad_frames(frame):
        with pytest.raises(ValueError, match=message):
            core.detect(**{**good, **change})  # type: ignore[arg-type]
    assert backend.calls == 0


def test_a_backend_breaking_its_contract_fails_loudly(frame: SyntheticFrame) -> None:
    core = DetectorCore(DetectorConfig(), MaskBackend(broken=True))
    with pytest.raises(RuntimeError, match="broke its contract: boxes float32 \\(1, 3\\)"):
        core.detect(frame.rgb, frame.depth, frame.K, frame.T_map_cam, "chair", frame.truth)


def test_registry_builds_the_configured_backend() -> None:
    from sage.services.detector.backend_sim import SimDetectorBackend

    backend = DETECTOR_BACKENDS.build(DetectorConfig(backend="sim"))
    assert isinstance(backend, SimDetectorBackend)
    assert backend.device == "cpu"


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"depth_min_m": 5.0, "depth_max_m": 4.0}, "depth_min_m 5.0 must be below depth_max_m 4.0"),
        ({"yoloe": {"imgsz_px": 650}}, "multiple of 32"),
        ({"yoloe": {"weights_path": "a.pt", "random_weights_yaml": "b.yaml"}}, "not both"),
        ({"sim": {"conf_floor": 0.9, "conf_ceiling": 0.5}}, "below sim.conf_floor"),
        ({"rate": 3.0}, "rate"),
    ],
)
def test_config_names_the_problem(fields: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        DetectorConfig.model_validate(fields)

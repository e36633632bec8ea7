"""MemoryConfig: DESIGN.md section 6 defaults and validators with messages that name the problem."""

from __future__ import annotations

import pydantic
import pytest

from sage.services.memory.config import THESIS_VOXEL_SIZE_M, MemoryConfig


def test_defaults_follow_the_design() -> None:
    config = MemoryConfig()
    r = config.retrieval
    assert (r.top_k, r.leaf_size_m, r.cluster_tolerance_m, r.min_points, r.max_points, r.percentile) == (
        10,
        0.03,
        0.15,
        100,
        25_000,
        75.0,
    )
    assert config.device == "CPU:0" and config.backend == "sim"
    assert config.tsdf.block_resolution_voxels == 8 and config.tsdf.voxel_size_m == 0.05
    assert pytest.approx(0.01953125) == THESIS_VOXEL_SIZE_M


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"retrieval": {"min_points": 500, "max_points": 100}}, "min_points"),
        ({"retrieval": {"similarity_low": 0.5, "similarity_high": 0.5}}, "similarity_low"),
        ({"retrieval": {"top_k": 20, "max_top_k": 10}}, "top_k"),
        ({"tsdf": {"depth_min_m": 3.0, "depth_max_m": 2.0}}, "depth_min_m"),
        ({"semantics": {"slots_per_block": 600}}, "slots_per_block"),
        ({"semantics": {"iou_weight": 0.0, "similarity_weight": 0.0}}, "cannot both be 0"),
        ({"device": "GPU"}, "CPU:0 or CUDA:0"),
        ({"tsdf": {"block_resolution_voxels": 12}}, "block_resolution_voxels"),
        ({"tsdf": {"voxel_size": 0.05}}, "voxel_size"),
    ],
)
def test_invalid_configs_are_rejected_with_a_reason(data: dict[str, object], message: str) -> None:
    with pytest.raises(pydantic.ValidationError, match=message):
        MemoryConfig.model_validate(data)

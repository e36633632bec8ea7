"""Configuration of the memory service: TSDF geometry, keyframes, semantic regions, retrieval, snapshots.

The memory is the thesis's OpenFusion stage (section 3.3): a TSDF volume whose voxels carry semantic
region ids, a dictionary of region embeddings, and a query that turns the regions most similar to a
prompt into object-level graph nodes. Defaults follow DESIGN.md section 6 where it gives a value, then
the thesis author's deployment (openfusion_ros: 0.5 m / 30 degree keyframe gate, 10/512 m voxels at
block resolution 8), then OpenFusion itself (truncation of 4 voxels, an IoU gate of 0.1 for matches).

The default voxel is 0.05 m, not the thesis's 0.0195 m (10/512 m): the simulator's rooms render at
320x240 and the service runs on the CPU, where 0.05 m keeps a keyframe under a few tens of
milliseconds. ``THESIS_VOXEL_SIZE_M`` records the thesis resolution for benchmarks and deployments.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from sage.common.config import ServiceSettings, StrictModel

THESIS_VOXEL_SIZE_M = 10.0 / 512.0
"""Voxel edge of the thesis deployment (OpenFusion's ScanNet setting, used by openfusion_ros)."""

_DEVICE_PATTERN = re.compile(r"^(CPU|CUDA):\d+$")


class TsdfConfig(StrictModel):
    """The Open3D VoxelBlockGrid: voxel size, blocks, the block budget and the integration range."""

    voxel_size_m: float = Field(
        default=0.05, gt=0.002, le=0.5, description="voxel edge; the thesis used 10/512 m (0.0195 m)"
    )
    block_resolution_voxels: Literal[8, 16] = Field(
        default=8, description="voxels per block edge (Open3D's block_resolution)"
    )
    block_count: int = Field(
        default=50_000,
        ge=16,
        le=20_000_000,
        description="block budget: the most blocks the map ever allocates (memory is reserved for them)",
    )
    integration_chunk_blocks: int = Field(
        default=2048,
        ge=64,
        le=1_000_000,
        description="blocks handed to one Open3D integrate call; the hash map reserves this much headroom",
    )
    depth_min_m: float = Field(default=0.1, ge=0.0, le=10.0, description="nearer returns are ignored")
    depth_max_m: float = Field(default=5.0, gt=0.1, le=100.0, description="farther returns are ignored")
    depth_units_per_m: float = Field(
        default=1000.0, gt=0.0, le=1e6, description="units per metre of uint16 depth images (1000: mm)"
    )
    truncation_voxels: float = Field(
        default=4.0, ge=1.0, le=32.0, description="TSDF truncation distance in voxels (OpenFusion: 4)"
    )

    @model_validator(mode="after")
    def _range(self) -> TsdfConfig:
        if self.depth_min_m >= self.depth_max_m:
            raise ValueError(
                f"depth_min_m ({self.depth_min_m}) must be below depth_max_m ({self.depth_max_m})"
            )
        return self

    @property
    def voxels_per_block(self) -> int:
        return int(self.block_resolution_voxels) ** 3


class KeyframeConfig(StrictModel):
    """Pose gate (thesis 3.3): a frame is integrated only from a viewpoint new to the map.

    A frame is a keyframe when, for every keyframe already integrated, the camera has moved more than
    ``translation_m`` or turned more than ``rotation_deg`` from it.
    """

    translation_m: float = Field(default=0.5, ge=0.0, le=100.0, description="openfusion_ros: 0.5 m")
    rotation_deg: float = Field(default=30.0, ge=0.0, le=180.0, description="openfusion_ros: 30 degrees")


class SemanticsConfig(StrictModel):
    """Per-voxel region labels and the association of a keyframe's segments with the map's regions."""

    slots_per_block: int = Field(
        default=64,
        ge=1,
        le=4096,
        description="labelled voxels kept per block (the most confident ones); 64 = one surface layer of an 8^3 block",
    )
    confidence_max: float = Field(
        default=5.0, gt=0.0, le=1000.0, description="cap of a voxel's winner-take-all confidence"
    )
    association_stride_px: int = Field(
        default=2, ge=1, le=16, description="pixel stride of the overlap images used for association"
    )
    min_iou: float = Field(
        default=0.1, ge=0.0, le=1.0, description="a match needs this IoU (OpenFusion: 0.1)"
    )
    min_similarity: float = Field(
        default=0.6, ge=-1.0, le=1.0, description="a match needs this embedding cosine similarity"
    )
    min_containment: float = Field(
        default=0.5,
        ge=0.0,
        le=1.0,
        description="an unmatched segment lying this much inside a similar region joins it (over-segmentation)",
    )
    iou_weight: float = Field(default=1.0, ge=0.0, le=10.0, description="weight of IoU in the assignment")
    similarity_weight: float = Field(
        default=0.5, ge=0.0, le=10.0, description="weight of cosine similarity in the assignment"
    )

    @model_validator(mode="after")
    def _some_weight(self) -> SemanticsConfig:
        if self.iou_weight == 0.0 and self.similarity_weight == 0.0:
            raise ValueError(
                "iou_weight and similarity_weight cannot both be 0: the assignment would be arbitrary"
            )
        return self


class RetrievalConfig(StrictModel):
    """Query: top-k regions, voxel downsampling, Euclidean clustering and node scores (thesis eq. 16 to 20)."""

    top_k: int = Field(
        default=10, ge=1, le=100, description="regions retrieved per query (thesis: 10, swept 5 to 25)"
    )
    max_top_k: int = Field(default=100, ge=1, le=1000, description="largest top_k a request may ask for")
    leaf_size_m: float = Field(default=0.03, gt=0.0, le=1.0, description="voxel-grid downsampling leaf")
    cluster_tolerance_m: float = Field(
        default=0.15, gt=0.0, le=5.0, description="Euclidean clustering distance"
    )
    min_points: int = Field(
        default=100, ge=1, description="smallest cluster kept (points after downsampling)"
    )
    max_points: int = Field(
        default=25_000, ge=1, description="largest cluster kept (points after downsampling)"
    )
    percentile: float = Field(default=75.0, ge=0.0, le=100.0, description="cluster score percentile (eq. 18)")
    group_similarity: float | None = Field(
        default=0.8,
        ge=-1.0,
        le=1.0,
        description="retrieved regions this similar are clustered together (instance-aware grouping); "
        "None clusters all top-k points together",
    )
    similarity_low: float = Field(
        default=0.0, ge=-1.0, lt=1.0, description="cosine similarity mapped to a point score of 0"
    )
    similarity_high: float = Field(
        default=1.0, gt=-1.0, le=1.0, description="cosine similarity mapped to a point score of 1"
    )

    @model_validator(mode="after")
    def _ordered(self) -> RetrievalConfig:
        if self.min_points > self.max_points:
            raise ValueError(f"min_points ({self.min_points}) must not exceed max_points ({self.max_points})")
        if self.similarity_low >= self.similarity_high:
            raise ValueError(
                f"similarity_low ({self.similarity_low}) must be below similarity_high ({self.similarity_high})"
            )
        if self.top_k > self.max_top_k:
            raise ValueError(f"top_k ({self.top_k}) must not exceed max_top_k ({self.max_top_k})")
        return self


class RevisionConfig(StrictModel):
    """Negative evidence: a region in view that the keyframe's segments no longer match loses belief.

    Each region holds a bounded log-odds that it is still where the map has it. A keyframe in which a
    region is visible (at least ``min_visible_voxels`` of its labelled voxels project into the image
    within ``max_range_m`` and are not behind the observed surface by more than
    ``occlusion_margin_voxels``) adds ``hit_log_odds`` when a segment of the keyframe is associated
    with it or matches it in place, and subtracts ``miss_log_odds`` otherwise. Regions at or below
    ``return_floor_log_odds`` are not returned by queries; at or below ``remove_floor_log_odds`` their
    voxel labels are erased. Off by default: the published experiments (E1, E4) ran without it, and
    E6 is the experiment that decides whether it helps.
    """

    enabled: bool = Field(default=False, description="revise region beliefs from negative evidence")
    initial_log_odds: float = Field(
        default=2.0, ge=-20.0, le=20.0, description="belief of a new region (2: confidence 0.88)"
    )
    hit_log_odds: float = Field(
        default=1.0, ge=0.0, le=20.0, description="gain per keyframe in which the region is seen and matched"
    )
    miss_log_odds: float = Field(
        default=1.0,
        gt=0.0,
        le=20.0,
        description="decay per keyframe in which the region is in view, unmatched",
    )
    max_log_odds: float = Field(
        default=4.0, ge=-20.0, le=20.0, description="upper bound of the belief (4: confidence 0.98)"
    )
    return_floor_log_odds: float = Field(
        default=0.0,
        ge=-20.0,
        le=20.0,
        description="regions at or below this are not returned (0: confidence 0.5)",
    )
    remove_floor_log_odds: float = Field(
        default=-2.0, ge=-20.0, le=20.0, description="regions at or below this lose their voxel labels"
    )
    min_visible_voxels: int = Field(
        default=20, ge=1, le=100_000, description="labelled voxels in view that make a region visible"
    )
    max_range_m: float = Field(
        default=4.0, gt=0.0, le=100.0, description="farther voxels give no evidence (segments get unreliable)"
    )
    occlusion_margin_voxels: float = Field(
        default=2.0,
        ge=0.0,
        le=32.0,
        description="a voxel this far (in voxels) behind the observed surface is occluded, not evidence",
    )

    @model_validator(mode="after")
    def _ordered(self) -> RevisionConfig:
        floors = (self.remove_floor_log_odds, self.return_floor_log_odds, self.initial_log_odds)
        if not floors[0] < floors[1] < floors[2] <= self.max_log_odds:
            raise ValueError(
                "revision needs remove_floor_log_odds < return_floor_log_odds < initial_log_odds <= max_log_odds, "
                f"got {self.remove_floor_log_odds}, {self.return_floor_log_odds}, {self.initial_log_odds}, "
                f"{self.max_log_odds}"
            )
        return self


class SnapshotConfig(StrictModel):
    """Automatic snapshots on disk, so that memory survives restarts."""

    directory: Path | None = Field(default=None, description="where snapshots go; None disables them")
    every_keyframes: int = Field(
        default=50, ge=0, description="snapshot after this many new keyframes; 0: never"
    )
    every_s: float = Field(
        default=300.0, ge=0.0, description="snapshot this often while the map changes; 0: never"
    )
    keep: int = Field(default=3, ge=1, le=1000, description="snapshots kept; older ones are deleted")
    restore_on_start: bool = Field(default=True, description="load the newest valid snapshot at start")
    max_file_bytes: int = Field(
        default=4 << 30, gt=0, description="larger snapshot files are refused unread (memory/load, restore)"
    )


class SimEmbeddingConfig(StrictModel):
    """The ``sim`` embedding backend: instance segments embedded by category name, with seeded noise.

    A segment's embedding is ``normalise(e + noise_std * n)`` where ``e`` is the text embedding of its
    category and ``n`` a Gaussian vector of unit expected norm, so its cosine with the clean category is
    about ``1 / sqrt(1 + noise_std^2)`` (0.96 at the default).
    """

    seed: int = Field(default=0, ge=0, description="noise seed; each frame's content picks its stream")
    noise_std: float = Field(default=0.3, ge=0.0, le=10.0, description="relative norm of the embedding noise")
    confidence_mean: float = Field(default=0.8, gt=0.0, le=1.0, description="mean segment confidence")
    confidence_std: float = Field(default=0.1, ge=0.0, le=1.0, description="spread of segment confidence")
    split_probability: float = Field(
        default=0.1, ge=0.0, le=1.0, description="chance that a segment is split in two (over-segmentation)"
    )
    merge_probability: float = Field(
        default=0.1,
        ge=0.0,
        le=1.0,
        description="chance that two touching segments merge (under-segmentation)",
    )
    min_segment_px: int = Field(default=50, ge=1, description="smaller instance segments are not reported")


class FastsamClipConfig(StrictModel):
    """The ``fastsam_clip`` embedding backend: FastSAM segments, one CLIP embedding per masked crop.

    Weights come from local paths or the Hugging Face cache and are never downloaded (``sage models
    check`` says what is missing and how to get it). ``segmenter_path`` is a FastSAM checkpoint
    (FastSAM-s.pt or FastSAM-x.pt, class-agnostic YOLOv8-seg models); the CLIP model is a
    ``CLIPModel`` or ``SiglipModel`` folder written by ``save_pretrained`` (``clip_model_path``) or the
    cache entry of ``clip_hf_model_id``.
    """

    segmenter_path: Path | None = Field(default=None, description="FastSAM checkpoint (.pt)")
    clip_model_path: Path | None = Field(
        default=None,
        description="CLIPModel/SiglipModel folder (save_pretrained, with its processor); "
        "empty means the Hugging Face cache entry of clip_hf_model_id",
    )
    clip_hf_model_id: str = Field(
        default="openai/clip-vit-base-patch32", description="the CLIP-family model looked up in the HF cache"
    )
    torch_device: Literal["cpu", "cuda"] = Field(default="cpu", description="where the two models run")
    imgsz_px: int = Field(default=640, ge=32, le=2048, description="FastSAM input size (long side)")
    conf_threshold: float = Field(default=0.4, ge=0.0, le=1.0, description="FastSAM mask confidence")
    iou_threshold: float = Field(default=0.9, ge=0.0, le=1.0, description="FastSAM NMS IoU")
    max_segments: int = Field(default=64, ge=1, le=512, description="most segments kept per keyframe")
    min_segment_px: int = Field(default=50, ge=1, description="smaller visible segments are dropped")
    crop_batch: int = Field(default=16, ge=1, le=256, description="masked crops per CLIP image batch")


class MemoryConfig(ServiceSettings):
    """The memory service: device, embedding backend and the parameters of each stage."""

    backend: str = Field(
        default="sim", pattern=r"^[a-z0-9_]{1,32}$", description="memory embedding backend (registry name)"
    )
    device: str = Field(default="CPU:0", description="Open3D device of the TSDF volume, CPU:0 or CUDA:0")
    integrate_rate_hz: float = Field(
        default=2.0, gt=0.0, le=100.0, description="frames offered to the keyframe gate per second"
    )
    tsdf: TsdfConfig = Field(default_factory=TsdfConfig)
    keyframe: KeyframeConfig = Field(default_factory=KeyframeConfig)
    semantics: SemanticsConfig = Field(default_factory=SemanticsConfig)
    retrieval: RetrievalConfig = Field(default_factory=RetrievalConfig)
    revision: RevisionConfig = Field(default_factory=RevisionConfig)
    snapshot: SnapshotConfig = Field(default_factory=SnapshotConfig)
    sim: SimEmbeddingConfig = Field(default_factory=SimEmbeddingConfig)
    fastsam_clip: FastsamClipConfig = Field(default_factory=FastsamClipConfig)

    @field_validator("device")
    @classmethod
    def _device(cls, device: str) -> str:
        if not _DEVICE_PATTERN.match(device):
            raise ValueError(f"device must look like CPU:0 or CUDA:0, got {device!r}")
        return device

    @model_validator(mode="after")
    def _slots_fit(self) -> MemoryConfig:
        voxels = self.tsdf.voxels_per_block
        if self.semantics.slots_per_block > voxels:
            raise ValueError(
                f"semantics.slots_per_block ({self.semantics.slots_per_block}) exceeds the {voxels} voxels of a block"
            )
        return self

"""MemoryCore end to end on a rendered room: retrieval, persistence, the budget, bad input, snapshots."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sage.common.sim_truth import SimTruth
from sage.common.text_encoder import TextEncoder
from sage.services.memory.config import MemoryConfig
from sage.services.memory.core import MemoryCore
from sage.services.memory.embedding import MEMORY_BACKENDS
from sage.services.memory.results import QueryResult
from sage.services.memory.snapshot import SnapshotError, list_snapshots

from .conftest import SyntheticRoom, observed_instances, survey_poses

WIDTH, HEIGHT = 320, 240
K = SyntheticRoom.intrinsics(WIDTH, HEIGHT)
CATEGORIES = ("bed", "chair", "table", "sofa", "tv", "toilet")


Frame = tuple[np.ndarray, np.ndarray, SimTruth, np.ndarray]


def _core(text_encoder: TextEncoder, **sections: dict[str, object]) -> MemoryCore:
    """A memory with a small block budget (the room needs about 1,100 blocks) unless told otherwise."""
    defaults: dict[str, dict[str, object]] = {"tsdf": {"block_count": 5_000}}
    config = MemoryConfig.model_validate(defaults | sections)
    return MemoryCore(config, MEMORY_BACKENDS.build(config, text_encoder))


def _survey(core: MemoryCore, frames: list[Frame]) -> None:
    for i, (rgb, depth, truth, T) in enumerate(frames):
        core.integrate(rgb, depth, K, T, float(i), truth)


def _nearest_instance(
    position: tuple[float, float, float], centroids: dict[int, np.ndarray]
) -> tuple[int, float]:
    distances = {i: float(np.linalg.norm(np.array(position) - c)) for i, c in centroids.items()}
    best = min(distances, key=distances.__getitem__)
    return best, distances[best]


@pytest.fixture(scope="module")
def frames(room: SyntheticRoom) -> list[Frame]:
    return [(*room.render(T, K, WIDTH, HEIGHT), T) for T in survey_poses()]


@pytest.fixture(scope="module")
def surveyed(text_encoder: TextEncoder, frames: list[Frame]) -> MemoryCore:
    core = _core(text_encoder)
    _survey(core, frames)
    return core


@pytest.fixture(scope="module")
def centroids(frames: list[Frame]) -> dict[int, np.ndarray]:
    views = [(depth, truth.instance_ids, K, T) for _, depth, truth, T in frames]
    return {i: centroid for i, (centroid, _) in observed_instances(views).items()}


def _copy(core: MemoryCore, text_encoder: TextEncoder) -> MemoryCore:
    copy = MemoryCore(core.config, MEMORY_BACKENDS.build(core.config, text_encoder))
    copy.import_state(core.export_state())
    return copy


@pytest.mark.parametrize("category", CATEGORIES)
def test_a_present_category_is_found_at_an_instance_and_ranked_first(
    surveyed: MemoryCore, room: SyntheticRoom, centroids: dict[int, np.ndarray], category: str
) -> None:
    result = surveyed.query(category)
    assert result.nodes, f"no node for {category}"
    best = result.nodes[0]
    instance, distance = _nearest_instance(best.position, centroids)
    assert room.categories[instance] == category
    assert distance <= 0.3
    # every node standing at an unrelated object scores below the best one
    for node in result.nodes[1:]:
        other, _ = _nearest_instance(node.position, centroids)
        if room.categories[other] != category:
            assert node.score < best.score
    assert [n.score for n in result.nodes] == sorted((n.score for n in result.nodes), reverse=True)
    assert all(0.0 <= n.score <= 1.0 and n.source == "memory" and n.observed for n in result.nodes)


def test_both_chairs_are_found(
    surveyed: MemoryCore, room: SyntheticRoom, centroids: dict[int, np.ndarray]
) -> None:
    found = {_nearest_instance(n.position, centroids) for n in surveyed.query("chair").nodes[:2]}
    assert {i for i, _ in found} == {2, 3}
    assert all(d <= 0.3 for _, d in found)


def test_a_synonym_finds_the_object(
    surveyed: MemoryCore, room: SyntheticRoom, centroids: dict[int, np.ndarray]
) -> None:
    instance, distance = _nearest_instance(surveyed.query("couch").nodes[0].position, centroids)
    assert room.categories[instance] == "sofa" and distance <= 0.3


def test_queries_do_not_change_the_memory(surveyed: MemoryCore) -> None:
    first = surveyed.query("table", with_points=True)
    _ = surveyed.query("bed")
    second = surveyed.query("table", with_points=True)
    _assert_same_result(first, second)


def test_query_with_points_returns_the_clusters_behind_the_nodes(surveyed: MemoryCore) -> None:
    result = surveyed.query("sofa", top_k=5, with_points=True)
    assert result.points is not None and result.point_scores is not None and result.point_node is not None
    assert result.points.dtype == np.float32 and result.points.shape[1] == 3
    for node in result.nodes:
        members = result.points[result.point_node == node.id]
        assert len(members) == node.n_points
        np.testing.assert_allclose(members.mean(axis=0), node.position, atol=1e-4)
    assert len(result.regions) <= 5


def _assert_same_result(a: QueryResult, b: QueryResult) -> None:
    assert a.nodes == b.nodes
    np.testing.assert_array_equal(a.regions, b.regions)
    for name in ("points", "point_scores", "point_node"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_save_then_load_gives_identical_query_results(
    surveyed: MemoryCore, text_encoder: TextEncoder, tmp_path: Path
) -> None:
    info = surveyed.save(tmp_path / "memory.sagemem")
    assert info.blocks == surveyed.stats().blocks_used and info.regions == surveyed.stats().regions
    restored = _core(text_encoder)
    restored.load(info.path)
    for category in (*CATEGORIES, "refrigerator"):
        _assert_same_result(
            surveyed.query(category, with_points=True), restored.query(category, with_points=True)
        )
    before, after = surveyed.stats(), restored.stats()
    assert replace(after, last_snapshot="") == replace(before, last_snapshot="")


def test_integration_is_deterministic(
    surveyed: MemoryCore, text_encoder: TextEncoder, frames: list[Frame]
) -> None:
    again = _core(text_encoder)
    _survey(again, frames)
    for category in CATEGORIES:
        _assert_same_result(
            surveyed.query(category, with_points=True), again.query(category, with_points=True)
        )


def test_uint16_millimetre_depth_is_accepted(text_encoder: TextEncoder, frames: list[Frame]) -> None:
    rgb, depth, truth, T = frames[0]
    metric, millimetres = _core(text_encoder), _core(text_encoder)
    metric.integrate(rgb, np.round(depth * 1000) / 1000, K, T, 0.0, truth)
    millimetres.integrate(rgb, np.round(depth * 1000).astype(np.uint16), K, T, 0.0, truth)
    assert metric.stats() == millimetres.stats()


def test_only_new_viewpoints_are_integrated(text_encoder: TextEncoder, frames: list[Frame]) -> None:
    core = _core(text_encoder)
    rgb, depth, truth, T = frames[0]
    assert core.integrate(rgb, depth, K, T, 0.0, truth).accepted
    again = core.integrate(rgb, depth, K, T, 1.0, truth)
    assert not again.accepted and "not a new viewpoint" in again.reason
    stats = core.stats()
    assert (stats.frames_received, stats.keyframes_integrated, stats.frames_skipped) == (2, 1, 1)


def test_a_frame_without_depth_is_skipped(text_encoder: TextEncoder, frames: list[Frame]) -> None:
    core = _core(text_encoder)
    rgb, depth, truth, T = frames[0]
    result = core.integrate(rgb, np.zeros_like(depth), K, T, 0.0, truth)
    assert not result.accepted and "no depth return" in result.reason


def test_budget_exhaustion_is_reported_and_queries_still_work(
    text_encoder: TextEncoder, frames: list[Frame]
) -> None:
    core = _core(text_encoder, tsdf={"block_count": 300, "integration_chunk_blocks": 64})
    reasons = []
    for i, (rgb, depth, truth, T) in enumerate(frames):
        result = core.integrate(rgb, depth, K, T, float(i), truth)
        assert result.accepted and result.blocks_used <= 300
        reasons.append(result.reason)
    stats = core.stats()
    assert stats.budget_exhausted and stats.blocks_used == 300 and stats.blocks_dropped > 0
    assert any("block budget exhausted" in r for r in reasons)
    assert isinstance(core.query("bed"), QueryResult)


def _bad_frames(frames: list[Frame]) -> list[tuple[str, dict[str, object]]]:
    rgb, depth, truth, T = frames[0]
    rotated = T.copy()
    rotated[:3, :3] *= 2.0
    skewed = K.copy()
    skewed[0, 1] = 1.0
    nan_pose = T.copy()
    nan_pose[0, 3] = np.nan
    negative = depth.copy()
    negative[0, 0] = -1.0
    return [
        ("rgb must have dtype uint8", {"rgb": rgb.astype(np.float32)}),
        ("rgb is 319x240 but depth is 320x240", {"rgb": rgb[:, :-1]}),
        (r"depth must be a float32 \(metres\) or uint16 .* got float64", {"depth": depth.astype(np.float64)}),
        ("depth must be a float32", {"depth": depth[None]}),
        ("depth has 1 negative values", {"depth": negative}),
        ("K must have dtype float64", {"K": K.astype(np.float32)}),
        ("K must be a pinhole matrix", {"K": skewed}),
        ("T_map_cam must be finite", {"T_map_cam": nan_pose}),
        ("T_map_cam must have shape", {"T_map_cam": T[:3]}),
        ("rotation block is not orthonormal", {"T_map_cam": rotated}),
        ("stamp_s must be a finite number", {"stamp_s": math.inf}),
        ("stamp_s must be a finite number", {"stamp_s": -1.0}),
        ("truth.instance_ids has shape", {"truth": SimTruth(truth.instance_ids[:-1])}),
        ("needs the simulator's SimTruth", {"truth": None}),
    ]


def test_malformed_frames_are_rejected_with_clear_errors(
    text_encoder: TextEncoder, frames: list[Frame]
) -> None:
    core = _core(text_encoder)
    rgb, depth, truth, T = frames[0]
    good = {"rgb": rgb, "depth": depth, "K": K, "T_map_cam": T, "stamp_s": 0.0, "truth": truth}
    for message, change in _bad_frames(frames):
        with pytest.raises(ValueError, match=message):
            core.integrate(**(good | change))
    stats = core.stats()
    assert (stats.keyframes_integrated, stats.blocks_used, stats.regions) == (0, 0, 0)  # nothing changed
    assert core.integrate(**good).accepted


@pytest.mark.parametrize(
    ("prompt", "top_k", "message"),
    [
        ("", 10, "non-empty"),
        ("   ", 10, "non-empty"),
        ("x" * 300, 10, "limit is 256"),
        ("bed", 0, "top_k must be an integer in 1..100"),
        ("bed", 101, "top_k must be an integer in 1..100"),
        ("bed", 2.5, "top_k must be an integer"),
        ("bed", True, "top_k must be an integer"),
    ],
)
def test_malformed_queries_are_rejected(
    surveyed: MemoryCore, prompt: str, top_k: object, message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        surveyed.query(prompt, top_k)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("embedding", "message"),
    [
        (np.ones(383, np.float32), r"shape \(384,\)"),
        (np.zeros(384, np.float32), "non-zero"),
        (np.full(384, np.nan, np.float32), "finite"),
        (np.ones(384, np.int32), "float32"),
    ],
)
def test_malformed_query_embeddings_are_rejected(
    surveyed: MemoryCore, embedding: np.ndarray, message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        surveyed.query_embedding(embedding, 10)


def test_query_embedding_matches_the_prompt_variant(surveyed: MemoryCore, text_encoder: TextEncoder) -> None:
    embedding = text_encoder.encode(["toilet"])[0]
    _assert_same_result(surveyed.query_embedding(embedding, 10, prompt="toilet"), surveyed.query("toilet"))


def test_an_empty_memory_answers_with_no_nodes(text_encoder: TextEncoder) -> None:
    result = _core(text_encoder).query("bed", with_points=True)
    assert result.nodes == [] and result.points is None


def test_clear_empties_the_memory(surveyed: MemoryCore, text_encoder: TextEncoder) -> None:
    core = _copy(surveyed, text_encoder)
    assert core.query("bed").nodes
    core.clear()
    stats = core.stats()
    assert (stats.blocks_used, stats.regions, stats.keyframes_integrated) == (0, 0, 0)
    assert core.query("bed").nodes == []


def test_loading_an_incompatible_or_corrupt_snapshot_leaves_the_memory_unchanged(
    surveyed: MemoryCore, text_encoder: TextEncoder, tmp_path: Path
) -> None:
    path = surveyed.save(tmp_path / "memory.sagemem").path
    other = _core(text_encoder, tsdf={"voxel_size_m": 0.04})
    with pytest.raises(ValueError, match="voxel_size_m"):
        other.load(path)
    small = _core(text_encoder, tsdf={"block_count": 100})
    with pytest.raises(ValueError, match="budget"):
        small.load(path)
    core = _copy(surveyed, text_encoder)
    path.write_bytes(path.read_bytes()[:-10])
    with pytest.raises(SnapshotError):
        core.load(path)
    _assert_same_result(core.query("bed"), surveyed.query("bed"))


def test_automatic_snapshots_follow_keyframes_and_time(
    text_encoder: TextEncoder, frames: list[Frame], tmp_path: Path
) -> None:
    core = _core(text_encoder, snapshot={"every_keyframes": 3, "every_s": 100.0, "keep": 2})
    assert core.maybe_snapshot(0.0, tmp_path) is None  # nothing to record yet; the clock starts
    for i, (rgb, depth, truth, T) in enumerate(frames[:2]):
        core.integrate(rgb, depth, K, T, float(i), truth)
    assert core.maybe_snapshot(1.0, tmp_path) is None  # 2 keyframes, 1 s: not due
    assert core.maybe_snapshot(100.0, tmp_path) is not None  # time
    assert core.maybe_snapshot(150.0, tmp_path) is None  # unchanged since
    for i, (rgb, depth, truth, T) in enumerate(frames[2:5]):
        core.integrate(rgb, depth, K, T, float(i), truth)
    path = core.maybe_snapshot(151.0, tmp_path)  # 3 keyframes
    assert path is not None and core.stats().last_snapshot == str(path)
    core.clear()
    assert core.maybe_snapshot(152.0, tmp_path) is not None  # a clear is recorded at once
    assert len(list_snapshots(tmp_path)) == 2  # keep


def test_restore_latest_skips_a_snapshot_cut_short_by_a_crash(
    surveyed: MemoryCore, text_encoder: TextEncoder, tmp_path: Path
) -> None:
    loaded = _copy(surveyed, text_encoder)
    first = loaded.maybe_snapshot(0.0, tmp_path)  # a loaded state is recorded at once
    assert first is not None
    newer = tmp_path / "memory-00000099.sagemem"
    newer.write_bytes(first.read_bytes()[:1000])
    (tmp_path / ".memory-00000100.sagemem.tmp-1").write_bytes(b"partial")
    restored = _core(text_encoder)
    info = restored.restore_latest(tmp_path)
    assert info is not None and info.path == first
    _assert_same_result(restored.query("chair"), surveyed.query("chair"))
    assert restored.maybe_snapshot(1.0, tmp_path) is None  # restoring is not a change
    assert _core(text_encoder).restore_latest(tmp_path / "missing") is None

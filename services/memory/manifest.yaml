service: memory
description: >-
  Persistent semantic 3D memory (thesis section 3.3, OpenFusion): TSDF volume with per-voxel region
  labels and a region embedding dictionary; answers text queries with memory graph nodes (top-k region
  retrieval, voxel downsampling, Euclidean clustering, 75th percentile score times log(size + 1)).
  Integrates keyframes only; snapshots itself to disk and restores the newest valid snapshot at start.
inputs:
  - key: sage/<robot>/sensors/rgbd
    message: sage.RGBDFrame
    description: RGB-D frames with intrinsics and camera pose; only new viewpoints (keyframes) are integrated (input rgbd)
  - key: sage/<robot>/sensors/rgbd_compressed
    message: sage.CompressedRGBDFrame
    description: the same frames with lossless depth, for a memory on another machine (input compressed)
outputs: []
queryables:
  - key: sage/<robot>/memory/query
    request: sage.MemoryQuery
    reply: sage.MemoryReply
    description: prompt and top_k to memory graph nodes, best first, optionally with the semantic point cloud
  - key: sage/<robot>/memory/save
    request: sage.MemoryPath
    reply: sage.Ack
    description: write a snapshot (empty path - the next one in snapshot.directory)
  - key: sage/<robot>/memory/load
    request: sage.MemoryPath
    reply: sage.Ack
    description: replace the memory by a snapshot (empty path - the newest valid one in snapshot.directory)
  - key: sage/<robot>/memory/clear
    request: sage.Empty
    reply: sage.Ack
    description: forget everything (the only way memory is emptied)
  - key: sage/<robot>/memory/stats
    request: sage.Empty
    reply: sage.MemoryStats
    description: keyframes, blocks used and budget, regions, bytes held, device
config:
  input: {default: rgbd, description: "rgbd (sensors/rgbd) or compressed (sensors/rgbd_compressed, for a remote memory)"}
  integrate_rate_hz: {default: 2.0, description: frames offered to the keyframe gate per second}
  backend: {default: sim, description: memory embedding backend (registry name)}
  device: {default: "CPU:0", description: Open3D device of the TSDF volume}
  tsdf.voxel_size_m: {default: 0.05, description: "voxel edge (thesis: 10/512 m = 0.0195 m)"}
  tsdf.block_resolution: {default: 8, description: voxels per block edge (8 or 16)}
  tsdf.block_count: {default: 50000, description: block budget; memory for it is reserved at start}
  tsdf.integration_chunk_blocks: {default: 2048, description: blocks per Open3D integrate call (hash map headroom)}
  tsdf.depth_min_m: {default: 0.1}
  tsdf.depth_max_m: {default: 5.0}
  tsdf.depth_scale: {default: 1000.0, description: units per metre of uint16 depth}
  tsdf.trunc_voxel_multiplier: {default: 4.0, description: truncation distance in voxels}
  keyframe.translation_m: {default: 0.5, description: a keyframe is this far from every earlier one ...}
  keyframe.rotation_deg: {default: 30.0, description: ... or turned this much from it}
  semantics.slots_per_block: {default: 64, description: labelled voxels kept per block}
  semantics.confidence_max: {default: 5.0, description: cap of the per-voxel winner-take-all confidence}
  semantics.association_stride_px: {default: 2}
  semantics.min_iou: {default: 0.1}
  semantics.min_similarity: {default: 0.6}
  semantics.min_containment: {default: 0.5}
  semantics.iou_weight: {default: 1.0}
  semantics.similarity_weight: {default: 0.5}
  retrieval.top_k: {default: 10}
  retrieval.max_top_k: {default: 100}
  retrieval.leaf_size_m: {default: 0.03}
  retrieval.cluster_tolerance_m: {default: 0.15}
  retrieval.min_points: {default: 100}
  retrieval.max_points: {default: 25000}
  retrieval.percentile: {default: 75.0}
  retrieval.group_similarity: {default: 0.8, description: "regions this similar are clustered together; null: all top-k points together"}
  retrieval.similarity_low: {default: 0.0, description: cosine mapped to point score 0}
  retrieval.similarity_high: {default: 1.0, description: cosine mapped to point score 1}
  snapshot.directory: {default: null, description: snapshot folder; null disables snapshots}
  snapshot.every_keyframes: {default: 50}
  snapshot.every_s: {default: 300.0}
  snapshot.keep: {default: 3}
  snapshot.restore_on_start: {default: true}
  sim.seed: {default: 0}
  sim.noise_std: {default: 0.3}
  sim.confidence_mean: {default: 0.8}
  sim.confidence_std: {default: 0.1}
  sim.split_probability: {default: 0.1}
  sim.merge_probability: {default: 0.1}
  sim.min_segment_px: {default: 50}

service: memory
description: >-
  Persistent semantic 3D memory (thesis section 3.3, OpenFusion): TSDF volume with per-voxel region
  labels and a region embedding dictionary; answers text queries with memory graph nodes (top-k region
  retrieval, voxel downsampling, Euclidean clustering, 75th percentile score times log(size + 1)).
  Integrates keyframes only; snapshots itself to disk and restores the newest valid snapshot at start.
  In fleet mode (fleet.robots) it declares its inputs, query and stats once per robot id (sage/<id>/...),
  integrates every robot's keyframes into one map in the common frame and answers each robot in its own
  map frame; save, load and clear stay on its own robot_id's keys.
inputs:
  - name: rgbd
    key: sage/<robot>/sensors/rgbd
    message: sage.RGBDFrame
    description: RGB-D frames with intrinsics and camera pose; only new viewpoints (keyframes) are integrated (while input is rgbd)
  - name: compressed
    key: sage/<robot>/sensors/rgbd_compressed
    message: sage.CompressedRGBDFrame
    description: the same frames with lossless depth, for a memory on another machine (while input is compressed)
outputs: []
queryables:
  - name: query
    key: sage/<robot>/memory/query
    request: sage.MemoryQuery
    reply: sage.MemoryReply
    description: prompt and top_k to memory graph nodes, best first, optionally with the semantic point cloud
  - name: save
    key: sage/<robot>/memory/save
    request: sage.MemorySnapshot
    reply: sage.Ack
    description: write snapshot NAME.sagemem in snapshot.directory (empty name - the next numbered one)
  - name: load
    key: sage/<robot>/memory/load
    request: sage.MemorySnapshot
    reply: sage.Ack
    description: replace the memory by snapshot NAME of snapshot.directory (empty name - the newest valid numbered one)
  - name: clear
    key: sage/<robot>/memory/clear
    request: sage.Empty
    reply: sage.Ack
    description: forget everything (the only way memory is emptied)
  - name: stats
    key: sage/<robot>/memory/stats
    request: sage.Empty
    reply: sage.MemoryStats
    description: keyframes, blocks used and budget, regions, bytes held, device
config:
  input: {default: rgbd, description: "rgbd (sensors/rgbd) or compressed (sensors/rgbd_compressed, for a remote memory)"}
  integrate_rate_hz: {default: 2.0, description: frames offered to the keyframe gate per second}
  backend: {default: sim, description: "memory embedding backend: sim (simulator truth) or fastsam_clip (RGB only)"}
  device: {default: "CPU:0", description: Open3D device of the TSDF volume}
  tsdf.voxel_size_m: {default: 0.05, description: "voxel edge (thesis: 10/512 m = 0.0195 m)"}
  tsdf.block_resolution_voxels: {default: 8, description: 'voxels per block edge (Open3D''s block_resolution)'}
  tsdf.block_count: {default: 50000, description: "block budget; memory for it is reserved at start (4 B per voxel)"}
  tsdf.integration_chunk_blocks: {default: 2048, description: blocks per Open3D integrate call (hash map headroom)}
  tsdf.depth_min_m: {default: 0.1, description: "nearer returns are ignored"}
  tsdf.depth_max_m: {default: 5.0, description: "farther returns are ignored"}
  tsdf.depth_units_per_m: {default: 1000.0, description: 'units per metre of uint16 depth images (1000: mm)'}
  tsdf.truncation_voxels: {default: 4.0, description: 'TSDF truncation distance in voxels (OpenFusion: 4)'}
  keyframe.translation_m: {default: 0.5, description: a keyframe is this far from every earlier one ...}
  keyframe.rotation_deg: {default: 30.0, description: ... or turned this much from it}
  semantics.slots_per_block: {default: 64, description: labelled voxels kept per block}
  semantics.confidence_max: {default: 5.0, description: cap of the per-voxel winner-take-all confidence}
  semantics.association_stride_px: {default: 2, description: "pixel stride of the overlap images used for association"}
  semantics.min_iou: {default: 0.1, description: "a match needs this IoU (OpenFusion: 0.1)"}
  semantics.min_similarity: {default: 0.6, description: "a match needs this embedding cosine similarity"}
  semantics.min_containment: {default: 0.5, description: "an unmatched segment lying this much inside a similar region joins it (over-segmentation)"}
  semantics.iou_weight: {default: 1.0, description: "weight of IoU in the assignment"}
  semantics.similarity_weight: {default: 0.5, description: "weight of cosine similarity in the assignment"}
  retrieval.top_k: {default: 10, description: "regions retrieved per query (thesis: 10, swept 5 to 25)"}
  retrieval.max_top_k: {default: 100, description: "largest top_k a request may ask for"}
  retrieval.leaf_size_m: {default: 0.03, description: "voxel-grid downsampling leaf"}
  retrieval.cluster_tolerance_m: {default: 0.15, description: "Euclidean clustering distance"}
  retrieval.min_points: {default: 100, description: "smallest cluster kept (points after downsampling)"}
  retrieval.max_points: {default: 25000, description: "largest cluster kept (points after downsampling)"}
  retrieval.percentile: {default: 75.0, description: "cluster score percentile (eq. 18)"}
  retrieval.group_similarity: {default: 0.8, description: "regions this similar are clustered together; null: all top-k points together"}
  retrieval.similarity_low: {default: 0.0, description: cosine mapped to point score 0}
  retrieval.similarity_high: {default: 1.0, description: cosine mapped to point score 1}
  revision.enabled: {default: false, description: "revise region beliefs from negative evidence (docs/memory.md, Revision)"}
  revision.initial_log_odds: {default: 2.0, description: "belief of a new region (2: confidence 0.88)"}
  revision.hit_log_odds: {default: 1.0, description: "gain per keyframe in which the region is seen and matched"}
  revision.miss_log_odds: {default: 1.0, description: "decay per keyframe in which the region is in view, unmatched"}
  revision.max_log_odds: {default: 4.0, description: "upper bound of the belief (4: confidence 0.98)"}
  revision.return_floor_log_odds: {default: 0.0, description: "regions at or below this are not returned (0: confidence 0.5)"}
  revision.remove_floor_log_odds: {default: -2.0, description: "regions at or below this lose their voxel labels"}
  revision.min_visible_voxels: {default: 20, description: "labelled voxels in view that make a region visible"}
  revision.max_range_m: {default: 4.0, description: "farther voxels give no evidence"}
  revision.occlusion_margin_voxels: {default: 2.0, description: "a voxel this far behind the observed surface is occluded, not evidence"}
  fleet.robots: {default: [], description: "robot ids whose frames it integrates and whose queries it answers; empty: robot_id only"}
  fleet.map_from_robot: {default: {}, description: "per robot id: [x_m, y_m, yaw_deg] of its map origin in the common frame; missing: identity"}
  snapshot.directory: {default: null, description: snapshot folder; null disables snapshots}
  snapshot.every_keyframes: {default: 50, description: "snapshot after this many new keyframes; 0: never"}
  snapshot.every_s: {default: 300.0, description: "snapshot this often while the map changes; 0: never"}
  snapshot.keep: {default: 3, description: "snapshots kept; older ones are deleted"}
  snapshot.restore_on_start: {default: true, description: "load the newest valid snapshot at start"}
  snapshot.max_file_bytes: {default: 4294967296, description: "larger snapshot files are refused unread (memory/load, restore)"}
  sim.seed: {default: 0, description: "noise seed; each frame's content picks its stream"}
  sim.noise_std: {default: 0.3, description: "relative norm of the embedding noise"}
  sim.confidence_mean: {default: 0.8, description: "mean segment confidence"}
  sim.confidence_std: {default: 0.1, description: "spread of segment confidence"}
  sim.split_probability: {default: 0.1, description: "chance that a segment is split in two (over-segmentation)"}
  sim.merge_probability: {default: 0.1, description: "chance that two touching segments merge (under-segmentation)"}
  sim.min_segment_px: {default: 50, description: "smaller instance segments are not reported"}
  fastsam_clip.segmenter_path: {default: null, description: "FastSAM checkpoint (.pt), e.g. FastSAM-s.pt"}
  fastsam_clip.clip_model_path: {default: null, description: "CLIPModel/SiglipModel save_pretrained folder; null - the HF cache entry of clip_hf_model_id"}
  fastsam_clip.clip_hf_model_id: {default: openai/clip-vit-base-patch32, description: "CLIP-family model looked up in the HF cache"}
  fastsam_clip.torch_device: {default: cpu, description: "where FastSAM and CLIP run (cpu or cuda)"}
  fastsam_clip.imgsz_px: {default: 640, description: "FastSAM input size"}
  fastsam_clip.conf_threshold: {default: 0.4, description: "FastSAM mask confidence"}
  fastsam_clip.iou_threshold: {default: 0.9, description: "FastSAM NMS IoU"}
  fastsam_clip.max_segments: {default: 64, description: "most segments kept per keyframe"}
  fastsam_clip.min_segment_px: {default: 50, description: "smaller visible segments are dropped"}
  fastsam_clip.crop_batch: {default: 16, description: "masked crops per CLIP image batch"}

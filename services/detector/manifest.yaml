service: detector
description: >-
  Promptable detection with instance masks on the newest RGB-D frame; each mask is lifted to the map
  frame with depth, intrinsics and pose (thesis eq. 21 to 25) and its largest spatial cluster becomes a
  detection graph node (centroid, mean confidence, instance id). Backends: yoloe (ultralytics YOLO-E
  with text prompts) or sim (sensor model on the simulator's instance ids).
inputs:
  - name: rgbd
    key: sage/<robot>/sensors/rgbd
    message: sage.RGBDFrame
    description: 'newest frame only (latest wins); replicas split the frames by seq (sage.common.replicas); the sim backend needs its truth field'
  - name: prompt
    key: sage/<robot>/task/prompt
    message: sage.TaskPrompt
    latched: true
    description: current target prompt; the zero-shot prompt is not used here
outputs:
  - name: nodes
    key: sage/<robot>/detector/nodes
    message: sage.NodeArray
    description: detection graph nodes of the frame (source detection, map-frame centroid, mean confidence)
  - name: overlay
    key: sage/<robot>/detector/overlay
    message: sage.Image
    description: JPEG of the frame with masks, boxes, labels and confidences, at overlay_rate_hz
config:
  backend: {default: sim, description: sim (sensor model) or yoloe (real model)}
  rate_hz: {default: 3.5, description: detection loop rate}
  overlay_rate_hz: {default: 1.0, description: overlay image publish rate}
  overlay_jpeg_quality: {default: 80, description: overlay JPEG quality}
  device: {default: cpu, description: cuda runs the model on the GPU when one is present}
  conf_threshold: {default: 0.25, description: detections below are dropped}
  max_detections: {default: 50, description: detections kept per frame at most}
  max_prompt_chars: {default: 256, description: longest accepted prompt}
  min_image_px: {default: 16, description: smallest accepted image side}
  depth_min_m: {default: 0.05, description: depth below is treated as invalid}
  depth_max_m: {default: 10.0, description: depth beyond is treated as invalid}
  voxel_size_m: {default: 0.05, description: leaf size of the grouping step (centroids use every point)}
  cluster_tolerance_m: {default: 0.15, description: points closer than this join one cluster}
  min_cluster_points: {default: 20, description: lifted points a node needs at least}
  yoloe.weights_path: {default: null, description: a YOLO-E segmentation checkpoint (.pt)}
  yoloe.random_weights_yaml: {default: null, description: 'an ultralytics model yaml such as yoloe-11s-seg.yaml built with random weights: for tests and benchmarks only, its detections mean nothing'}
  yoloe.text_embeddings_path: {default: null, description: 'prompt embeddings precomputed with YOLOE.save_prompt_embeddings (.npz: embeddings (1, n, 512), names, model)'}
  yoloe.text_model_path: {default: null, description: a local MobileCLIP TorchScript text encoder (mobileclip_blt.ts) for prompts missing from text_embeddings_path; needs ultralytics' CLIP package}
  yoloe.imgsz_px: {default: 640, description: 'network input size (longest side; ultralytics'' imgsz)'}
  yoloe.iou_threshold: {default: 0.7, description: NMS IoU threshold}
  sim.seed: {default: 0, description: 'noise seed; frames, instances and hallucination windows pick streams'}
  sim.relevance_midpoint: {default: 0.75, description: prompt-category cosine at which relevance is one half}
  sim.relevance_width: {default: 0.04, description: logistic width of relevance}
  sim.detect_prob_max: {default: 0.95, description: detection probability ceiling}
  sim.area_scale_fraction_of_image: {default: 0.01, description: image share at which the area factor reaches 1 - 1/e}
  sim.truncation_penalty: {default: 0.4, description: visibility lost when the box touches all four image borders}
  sim.distance_half_m: {default: 6.0, description: distance of half visibility}
  sim.distance_width_m: {default: 0.75, description: logistic width of distance}
  sim.conf_floor: {default: 0.2, description: confidence at zero relevance}
  sim.conf_ceiling: {default: 0.9, description: confidence at full relevance}
  sim.quality_offset_std: {default: 0.1, description: 'spread of the persistent per-(instance, prompt) confidence offset'}
  sim.conf_noise_std: {default: 0.03, description: per-frame Gaussian confidence noise}
  sim.miss_rate: {default: 0.06, description: 'share of (instance, prompt) pairs the detector persistently fails on'}
  sim.miss_relevance: {default: 0.15, description: relevance of such a pair at most (an odd-looking object)}
  sim.lookalike_rate: {default: 0.9, description: share of instances of a very similar category that look like the prompt}
  sim.lookalike_cosine_midpoint: {default: 0.48, description: prompt-category cosine at which the lookalike share is half}
  sim.lookalike_cosine_width: {default: 0.04, description: logistic width of the lookalike share}
  sim.lookalike_relevance: {default: [0.95, 1.0], description: range of a lookalike's relevance (drawn once per instance and prompt)}
  sim.lookalike_detail_scale_fraction_of_image: {default: 0.15, description: "image share at which a lookalike's view detail reaches 1 - 1/e"}
  sim.lookalike_detail_drop: {default: 0.8, description: "share of a lookalike's confusion lost when seen in full detail (close up, large)"}
  sim.hallucination_window_frames: {default: 10, description: frame seqs a hallucination lasts at most (the runner's camera frames)}
  sim.hallucination_rate_per_window: {default: 0.015, description: probability that a window holds a hallucination}
  sim.hallucination_conf_mean: {default: 0.45, description: their mean confidence}
  sim.hallucination_conf_std: {default: 0.1, description: their confidence spread}
  sim.hallucination_min_px: {default: 50, description: an object needs this many pixels in view to carry a hallucination}

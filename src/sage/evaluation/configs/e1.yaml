# E1 (thesis 5.1): SAGE against the baselines, all in the same simulator, at 200 queries per arm (40 test
# scenes x 1 start x 5 queries; about 1.3 hours on 2 idle cores). A quick look: --set num_scenes=3.
# The full protocol: --set num_scenes=50 --set starts_per_scene=2 --set time_limit_s=300
name: e1
description: "E1: SAGE vs nearest-frontier, VLFM, SAGE without memory, SAGE beta 0 / 1 and the ground-truth oracle"
split: test
num_scenes: 40
starts_per_scene: 1
queries_per_episode: 5
time_limit_s: 120
workers: 2
example_trajectories: 4
stack:
  sim.raycast_threads: 1
  # The raster camera (docs/simulator.md, "Camera backends": the ray caster's depth and ids on every
  # interior pixel, about 4.5x faster): every arm sees the same renderer, so the comparison is unchanged.
  sim.renderer: raster
arms:
  - name: sage
    description: "SAGE, DESIGN.md section 6 defaults (beta 0.6, top-k 10, Noisy-OR of all sources)"
  - name: nearest_frontier
    description: >-
      geometric exploration: the frontier nearest along a path on the inflated map
      (frontiers.ranking nearest), detector-only fusion with SAGE's two-stage confirmation, no memory,
      no relevance filtering of frontiers
    memory: "off"
    overrides:
      coordinator.relevance.exploration.suppress: false
      coordinator.fusion.variant: detector
      coordinator.frontiers.ranking: nearest
  - name: vlfm
    description: >-
      VLFM as its code does it (docs/evaluation.md lists what still differs): its value map (cos^2
      confidence over the FOV, confidence-weighted average, no decay, 5 m depth range), the frontier of
      highest value (median within 0.5 m) with no costmap or proximity terms, single-stage confirmation
      at its detector threshold 0.8, no memory, no relevance filtering
    memory: "off"
    overrides:
      coordinator.value_map.fusion: vlfm
      coordinator.value_map.max_range_m: 5.0
      coordinator.frontiers.ranking: value
      coordinator.frontiers.value_pooling: median
      coordinator.frontiers.value_query_radius_m: 0.5
      coordinator.fusion.variant: detector
      coordinator.detection.soft_threshold: 0.8
      coordinator.detection.hard_threshold: 0.8
      coordinator.detection.sustained_s: 0.0
      coordinator.detection.verification: false
      coordinator.relevance.exploration.suppress: false
      coordinator.relevance.detection.suppress: false
  - name: sage_no_memory
    description: >-
      SAGE's exploration without its memory (the former "VLFM-like" arm): eq. 14 value map, eq. 31
      ranking with costmap and proximity terms at beta 1, detector-only fusion, two-stage confirmation,
      no memory, no relevance filtering of frontiers
    memory: "off"
    overrides:
      coordinator.relevance.exploration.suppress: false
      coordinator.fusion.variant: detector
      coordinator.fusion.beta: 1.0
  - name: sage_beta0
    description: "SAGE with beta 0 (memory only)"
    overrides:
      coordinator.fusion.beta: 0.0
  - name: sage_beta1
    description: "SAGE with beta 1 (exploration only; memory still fuses into detections)"
    overrides:
      coordinator.fusion.beta: 1.0
  - name: oracle
    description: "ground truth: straight to the nearest success cell by the geodesic path (upper bound)"
    policy: oracle

# E1 (thesis 5.1): SAGE against the baselines, all in the same simulator.
# Sized to run in about 30 minutes on 2 cores; the protocol scale is
#   sage eval run --config e1 --set num_scenes=50 --set starts_per_scene=2 --set time_limit_s=300
name: e1
description: "E1: SAGE vs nearest-frontier, VLFM-like, SAGE beta 0 / 1 and the ground-truth oracle"
split: test
num_scenes: 3
starts_per_scene: 1
queries_per_episode: 5
time_limit_s: 120
workers: 2
example_trajectories: 4
stack:
  sim.raycast_threads: 1
arms:
  - name: sage
    description: "SAGE, DESIGN.md section 6 defaults (beta 0.6, top-k 10, Noisy-OR of all sources)"
  - name: nearest_frontier
    description: >-
      geometric exploration: the nearest frontier (straight-line distance, through a steep proximity
      weight; value map, costmap and memory out of the ranking), detector-only confirmation, no
      relevance filtering of frontiers
    memory: "off"
    overrides:
      coordinator.relevance.exploration.suppress: false
      coordinator.fusion.variant: detector
      coordinator.fusion.beta: 1.0
      coordinator.frontiers.score_floor: 1.0
      coordinator.fusion.lambda_cost: 0.0
      coordinator.fusion.alpha_prox: 100.0
      coordinator.fusion.r_prox_m: 10.0
  - name: vlfm_like
    description: "VLFM-like: value-map guided frontiers, detector-only confirmation, no memory, no relevance filtering"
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

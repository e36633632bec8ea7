# E6 (beyond the thesis): a memory that notices change. Homes change before every query after the
# first (2 objects moved, preferring later queries' targets, 1 removed; docs/evaluation.md, "Changing
# homes"), so the memory's picture of the home is partly stale. SAGE without and with negative evidence
# in the memory (docs/memory.md, "Revision"), memory-less VLFM, and the oracle as the upper bound.
# Sized like E1's shipped run; the protocol scale is
#   sage eval run --config e6 --set num_scenes=50 --set starts_per_scene=2 --set time_limit_s=300
name: e6
description: "E6: SAGE with and without memory revision, and memory-less VLFM, in homes that change between queries"
split: test
num_scenes: 3
starts_per_scene: 1
queries_per_episode: 5
time_limit_s: 120
workers: 2
example_trajectories: 4
home_changes:
  moves: 2
  removals: 1
  additions: 0
  seed: 0
stack:
  sim.raycast_threads: 1
  sim.renderer: raster
arms:
  - name: sage
    description: "SAGE, DESIGN.md section 6 defaults; its memory only adds evidence (revision off)"
  - name: sage_revision
    description: "SAGE whose memory revises regions it sees empty (memory.revision.enabled, defaults)"
    overrides:
      memory.revision.enabled: true
  - name: vlfm
    description: "VLFM as in E1 (no memory, so nothing stale to follow)"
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
  - name: oracle
    description: "ground truth: straight to where the target is now (upper bound)"
    policy: oracle

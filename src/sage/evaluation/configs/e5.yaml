# E5 (thesis 5.5): per-stage latency of each core in the synchronous runner, the rate each could
# sustain, and memory use (TSDF blocks, bytes). Every run records these; this one is SAGE only.
name: e5
description: "E5: per-stage latency, implied max rates and memory of each component (SAGE only)"
split: test
num_scenes: 2
starts_per_scene: 1
queries_per_episode: 5
time_limit_s: 120
workers: 1
stack:
  sim.raycast_threads: 1
arms:
  - name: sage

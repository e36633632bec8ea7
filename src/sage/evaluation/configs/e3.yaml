# E3 (thesis 5.3): memory retrieval top-k from 5 to 25 in steps of 5, memory-dominant (beta 0) and
# balanced (beta 0.6). Fixed start pose per scene, as in the thesis; dev split.
name: e3
description: "E3: memory top-k swept 5 to 25 at beta 0 and 0.6 (dev split)"
split: dev
num_scenes: 2
starts_per_scene: 1
queries_per_episode: 5
time_limit_s: 120
workers: 2
stack:
  sim.raycast_threads: 1
arms:
  - name: sage
    sweep:
      coordinator.fusion.beta: [0.0, 0.6]
      coordinator.behavior.top_k: [5, 10, 15, 20, 25]

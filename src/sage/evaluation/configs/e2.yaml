# E2 (thesis 5.2): the exploration weight beta from 0 to 1 in steps of 0.2. A tuning experiment:
# it runs on the dev split. Protocol scale: --set num_scenes=20 --set starts_per_scene=2
name: e2
description: "E2: exploration-memory weight beta swept 0 to 1 (dev split)"
split: dev
num_scenes: 2
starts_per_scene: 1
queries_per_episode: 5
time_limit_s: 120
workers: 2
reference_arm: "sage[beta=0.6]"  # the thesis's value: every other beta is paired with it
stack:
  sim.raycast_threads: 1
  sim.renderer: raster  # as the other experiments (docs/simulator.md, "Camera backends")
arms:
  - name: sage
    sweep:
      coordinator.fusion.beta: [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]

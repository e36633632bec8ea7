# CI smoke test: 2 episodes of 2 short queries, 2 workers; checks the harness end to end and measures
# throughput (`sage eval --config smoke --json`). Numbers from it say nothing about the method.
name: smoke
description: CI smoke run of the harness (2 episodes x 2 queries, 40 s limit, 2 workers)
split: dev
num_scenes: 2
starts_per_scene: 1
queries_per_episode: 2
time_limit_s: 40
workers: 2
example_trajectories: 1
stack:
  sim.raycast_threads: 1
  # the raster camera (docs/simulator.md): the same outcomes as the ray caster on these seeds
  # (docs/benchmarks.md, "Evaluation throughput"), several times less CPU per frame
  sim.renderer: raster
arms:
  - name: sage
    description: SAGE with the DESIGN.md section 6 defaults (beta 0.6, top-k 10, all fusion sources)

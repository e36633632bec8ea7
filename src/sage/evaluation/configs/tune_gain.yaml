# Issue 19, item 2: the value map's update gain (alpha of eq. 14, DESIGN.md: "to be tuned") chosen on the
# dev split at 100 queries per value (20 dev scenes x 1 start x 5 queries). A tuning run: never on test.
# beta is left at 0.6 here; its own sweep is e2 (--set num_scenes=20 for the same scale).
name: tune_gain
description: "Tuning (dev split): the value-map update gain alpha of eq. 14 at 100 queries per value"
split: dev
num_scenes: 20
starts_per_scene: 1
queries_per_episode: 5
time_limit_s: 120
workers: 2
stack:
  sim.raycast_threads: 1
  sim.renderer: raster
arms:
  - name: sage
    sweep:
      coordinator.value_map.update_gain: [0.01, 0.03, 0.1, 0.3]

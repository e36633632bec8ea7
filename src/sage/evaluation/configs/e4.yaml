# E4 (thesis 5.4): the four fusion variants, run at the operational confirmation threshold
# tau = 0.8 (hard threshold); confusion matrices at tau = 0.5, 0.6, 0.8 and precision-recall curves
# (tau 0 to 1 in steps of 0.01) come post hoc from the recorded fused scores of every track.
# 200 queries per variant (40 test scenes x 1 start x 5 queries, the episodes of E1; about 45 minutes on 2
# idle cores); a quick look: --set num_scenes=3. Each variant is paired with "all", SAGE's fusion.
name: e4
description: "E4: fusion variants detector / +map / +memory / all at tau 0.8, post-hoc PR"
split: test
num_scenes: 40
reference_arm: "fusion[variant=all]"
starts_per_scene: 1
queries_per_episode: 5
time_limit_s: 120
workers: 2
stack:
  sim.raycast_threads: 1
  sim.renderer: raster  # as E1, so that fusion[variant=all] runs E1's sage arm on E1's episodes
arms:
  - name: fusion
    sweep:
      coordinator.fusion.variant: [detector, detector+map, detector+memory, all]

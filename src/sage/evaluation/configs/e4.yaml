# E4 (thesis 5.4): the four fusion variants, run at the operational confirmation threshold
# tau = 0.8 (hard threshold); confusion matrices at tau = 0.5, 0.6, 0.8 and precision-recall curves
# (tau 0 to 1 in steps of 0.01) come post hoc from the recorded fused scores of every track.
name: e4
description: "E4: fusion variants detector / +map / +memory / all at tau 0.8, post-hoc PR"
split: test
num_scenes: 3
starts_per_scene: 1
queries_per_episode: 5
time_limit_s: 120
workers: 2
stack:
  sim.raycast_threads: 1
arms:
  - name: fusion
    sweep:
      coordinator.fusion.variant: [detector, detector+map, detector+memory, all]

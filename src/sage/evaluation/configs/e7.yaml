# E7 (issue 22): one robot against two and three on the same episodes. Every robot of an arm starts in
# one region (robot0 at the episode's start pose, as in E1; the others seeded within 4 m of path from it),
# shares one memory and searches the same query at once; with coordination on, frontier and memory goals
# are claimed and a target confirmed by one robot ends the query for all. The question is how the time
# to find and the total path per query scale with the fleet, paired with the single robot query by query.
# 60 queries per arm (20 test scenes x 1 start x 3 queries: 20 episodes for the bootstrap, at the cost
# this machine allowed, about an hour on 2 cores); an arm of N robots costs about N single robots.
# More: --set queries_per_episode=5 (E1's episodes); a quick look: --set num_scenes=2.
name: e7
description: "E7: one robot against two and three (coordinated, and two uncoordinated) on the same episodes"
split: test
num_scenes: 20
reference_arm: solo
starts_per_scene: 1
queries_per_episode: 3
time_limit_s: 120
workers: 2
stack:
  sim.raycast_threads: 1
  sim.renderer: raster  # as E1
fleet:
  start_within_m: 4.0
arms:
  - name: solo
    description: "SAGE alone (E1's sage arm)"
  - name: fleet2
    description: "two robots, one memory, claims and found-ends-all"
    robots: 2
    overrides:
      coordinator.fleet.enabled: true
  - name: fleet3
    description: "three robots, one memory, claims and found-ends-all"
    robots: 3
    overrides:
      coordinator.fleet.enabled: true
  - name: fleet2_uncoordinated
    description: "two robots sharing the memory only: no claims, and each searches until its own end"
    robots: 2

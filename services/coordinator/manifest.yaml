service: coordinator
description: >-
  Exploration and decision making (thesis sections 3.2, 3.5, 3.6): the task's exploration map ray cast
  from the recorded poses, the inflated map, frontiers (algorithm 1), the per-prompt value map (algorithm
  4), frontier scores (algorithms 2, 3), three relevance maps, exploration-memory weighting (eqs. 26 to
  32), weighted Noisy-OR detection fusion (eqs. 33 to 38) and the search behavior tree (appendix A).
  Runs on the CPU; follows the liveliness tokens of scorer, detector and memory and fuses without a
  source that is gone.
inputs:
  - name: occupancy
    key: sage/<robot>/map/occupancy
    message: sage.OccupancyGrid
    description: the SLAM grid (int8 -1 unknown, 0 free, 100 occupied); every map of the coordinator lives on it
  - name: pose
    key: sage/<robot>/state/pose
    message: sage.PoseStamped
    description: base pose in the map frame; recorded for the exploration map while a task runs
  - name: similarity
    key: sage/<robot>/scorer/similarity
    message: sage.Similarity
    description: one cosine similarity per prompt with the frame's camera pose; updates the value map
  - name: detections
    key: sage/<robot>/detector/nodes
    message: sage.NodeArray
    description: detection graph nodes of one frame (instance id, map-frame centroid, mean confidence)
  - name: overlay
    key: sage/<robot>/detector/overlay
    message: sage.Image
    description: newest detector overlay, saved with the result when a target is confirmed (capture)
  - name: fleet_claims
    key: sage/<robot>/fleet/claim
    message: sage.FleetClaim
    fleet: true
    description: 'every robot''s exploration-goal claim (fleet.enabled only; read from sage/*/fleet/claim): nodes near another robot''s live claim are not chosen'
  - name: fleet_found
    key: sage/<robot>/fleet/found
    message: sage.FleetFound
    fleet: true
    description: 'every robot''s confirmed targets (fleet.enabled only; read from sage/*/fleet/found): a search for the same prompt ends, found by robot k'
outputs:
  - name: prompt
    key: sage/<robot>/task/prompt
    message: sage.TaskPrompt
    latched: true
    description: the task's target prompt and zero-shot value-map prompt (latest kept for late joiners)
  - name: status
    key: sage/<robot>/search/status
    message: sage.SearchStatus
    description: phase, outcome, goal, best scores, elapsed time and sources alive, while a search runs
  - name: map
    key: sage/<robot>/search/map
    message: sage.SearchMap
    description: 'the running search''s target value map and its confidence (float32 in [0, 1]), at maps_rate_hz, for viewers'
  - name: nodes
    key: sage/<robot>/search/nodes
    message: sage.NodeArray
    description: 'the running search''s weighed frontier and memory candidates, then its detection tracks, best first, at maps_rate_hz'
  - name: claim
    key: sage/<robot>/fleet/claim
    message: sage.FleetClaim
    description: 'this robot''s exploration goal in the fleet''s common frame, sent before it drives there and every fleet.claim_period_s while it does; a release when it ends (fleet.enabled only)'
  - name: found
    key: sage/<robot>/fleet/found
    message: sage.FleetFound
    description: 'the target this robot confirmed, in the common frame, once per search (fleet.enabled only)'
queryables:
  - name: start
    key: sage/<robot>/search/start
    request: sage.SearchRequest
    reply: sage.SearchAccepted
    description: start a search (prompt, optional zero-shot prompt, time limit, soft and hard thresholds)
  - name: cancel
    key: sage/<robot>/search/cancel
    request: sage.TaskRef
    reply: sage.Ack
    description: cancel the running search; its navigation goal is cancelled
  - name: status
    key: sage/<robot>/search/status
    request: sage.TaskRef
    reply: sage.SearchStatus
    description: the current or last search's status
  - name: result
    key: sage/<robot>/search/result
    request: sage.TaskRef
    reply: sage.SearchResult
    description: how a finished search ended (outcome, reason, poses, path length, target, image)
  - name: view
    key: sage/<robot>/search/view
    request: sage.Empty
    reply: sage.ImageSet
    description: the coordinator's maps and nodes as PNGs, by name (what sage view and sage demo save)
uses:
  - name: nav_goto
    key: sage/<robot>/nav/goto
    request: sage.NavGoal
    reply: sage.NavResult
    description: navigate_to_pose for exploration goals and approach poses
  - name: nav_spin
    key: sage/<robot>/nav/spin
    request: sage.NavSpin
    reply: sage.NavResult
    description: in-place spins for observation and realignment
  - name: nav_cancel
    key: sage/<robot>/nav/cancel
    request: sage.NavCancel
    reply: sage.Ack
    description: cancel the goto or spin started by request_id (a preempted goal or spin)
  - name: memory_query
    key: sage/<robot>/memory/query
    request: sage.MemoryQuery
    reply: sage.MemoryReply
    description: memory graph nodes for the target prompt, every coordinator.behavior.memory_query_period_s
config:
  coordinator.tick_rate_hz: {default: 5.0, description: 'behavior-tree ticks per second (a core parameter: the synchronous runner ticks at the same rate)'}
  coordinator.robot_radius_m: {default: 0.18, description: 'base radius (DESIGN.md section 5.4), the one the inflated map, costmap and approach poses use; a stack''s sim.base.radius_m must agree'}
  coordinator.safety_margin_m: {default: 0.07, description: 'added to the radius for the inflated map and approach poses (0.25 m total)'}
  coordinator.camera.hfov_deg: {default: 79.0, description: 'horizontal field of view of the camera the scorer sees through; the exploration and value maps cast it, and a stack''s sim.camera.hfov_deg must agree'}
  coordinator.exploration_map.max_range_m: {default: 7.0, description: 'how far a recorded pose counts as seen (DESIGN.md ''sight horizon'' 7 to 10 m)'}
  coordinator.exploration_map.footprint_radius_m: {default: 0.5, description: 'cells this close to a recorded pose count as explored: the camera cannot see the floor beside the base, but the base has been there (our choice; without it, holes around the robot''s own path become frontiers)'}
  coordinator.exploration_map.pose_min_translation_m: {default: 0.05, description: 'a pose is recorded once the base moved this far since the last one'}
  coordinator.exploration_map.pose_min_rotation_deg: {default: 5.0, description: '... or turned this far; keeps the recorded set small at 10 Hz poses'}
  coordinator.frontiers.min_cluster_cells: {default: 5, description: 'N_min of algorithm 1'}
  coordinator.frontiers.max_cluster_cells: {default: 500, description: 'N_max of algorithm 1'}
  coordinator.frontiers.match_distance_m: {default: 0.5, description: 'd_match for keeping frontier ids over time'}
  coordinator.frontiers.value_query_radius_m: {default: 0.3, description: 'r of algorithm 2 (max-pooling radius)'}
  coordinator.frontiers.score_floor: {default: 0.02, description: 'lower bound of a frontier''s score before eq. 31 (author''s implementation), so that proximity still ranks frontiers when the value map is empty or the scorer is down'}
  coordinator.frontiers.value_pooling: {default: max, description: 'how the value map is pooled within value_query_radius_m of a frontier: ''max'' (algorithm 2) or ''median'' of the cells with a value above 0 (VLFM''s sort_waypoints)'}
  coordinator.frontiers.ranking: {default: sage, description: '''sage'': eqs. 26 to 31 (score floor, proximity, costmap, beta); ''value'': the pooled value alone, highest first (VLFM); ''nearest'': shortest path on the inflated map from the robot, nearest first (classic frontier exploration)'}
  coordinator.value_map.max_range_m: {default: 10.0, description: 'cells farther than this are not updated'}
  coordinator.value_map.angular_sigma_fraction_of_fov: {default: 0.125, description: 'sigma of eq. 13 = camera.hfov_deg * this; 0.125 is the author''s (hfov / 2) / 4'}
  coordinator.value_map.update_gain: {default: 0.01, description: 'alpha of eq. 14 (DESIGN.md: to be tuned)'}
  coordinator.value_map.decay: {default: 0.999, description: 'lambda of eq. 15; 1.0 is used while observing (spinning in place)'}
  coordinator.value_map.decay_min_translation_m: {default: 0.05, description: 'delta_move of algorithm 4: one decay step per this much travel'}
  coordinator.value_map.fusion: {default: sage, description: '''sage'': eqs. 13 to 15 (Gaussian angular confidence, gain alpha, decayed max confidence); ''vlfm'': VLFM''s value map (cos^2 confidence over the FOV, confidence-weighted average of stored and new value, no decay; the gain, sigma and decay fields are then unused)'}
  coordinator.value_map.vlfm_use_max_confidence: {default: false, description: 'with fusion ''vlfm'': VLFM''s use_max_confidence switch (its experiments'' default false): a cell takes the new value and confidence where the new confidence is higher, instead of the weighted average'}
  coordinator.relevance.exploration.sector_fov_deg: {default: 70.0, description: 'width of the sector that accumulates relevance (thesis: 70 degrees); a parameter of the method, not the camera''s field of view (camera.hfov_deg)'}
  coordinator.relevance.exploration.max_range_m: {default: 3.0, description: 'cells farther than this accumulate nothing'}
  coordinator.relevance.exploration.radial_sigma_fraction_of_range: {default: 0.2, description: 'sigma_r of eq. 39 = max_range_m * this'}
  coordinator.relevance.exploration.angular_sigma_fraction_of_fov: {default: 0.1, description: 'sigma_theta of eq. 13 = sector_fov_deg * this (author''s implementation)'}
  coordinator.relevance.exploration.increment: {default: 0.5, description: 'relevance added per update at full weight'}
  coordinator.relevance.exploration.decay: {default: 1.0, description: 'factor applied to the whole map per update'}
  coordinator.relevance.exploration.update_rate_hz: {default: 10.0, description: 'updates per second of sim time, so increments do not depend on tick rate'}
  coordinator.relevance.exploration.suppress_threshold: {default: 1.0, description: 'a node whose relevance is at or above this is suppressed'}
  coordinator.relevance.exploration.max_value: {default: 2.0, description: 'relevance is clamped here so that decay can release a region in bounded time'}
  coordinator.relevance.exploration.query_radius_m: {default: 0.5, description: 'a node''s relevance is the maximum within this radius (object centroids often sit inside an occupied footprint that rays never enter)'}
  coordinator.relevance.exploration.exempt_min_score: {default: null, description: 'nodes whose own score is at or above this are never suppressed'}
  coordinator.relevance.exploration.suppress: {default: true, description: 'false: accumulate but withhold no node (baselines without relevance filtering)'}
  coordinator.relevance.memory.sector_fov_deg: {default: 70.0, description: 'width of the sector that accumulates relevance (thesis: 70 degrees); a parameter of the method, not the camera''s field of view (camera.hfov_deg)'}
  coordinator.relevance.memory.max_range_m: {default: 3.5, description: 'cells farther than this accumulate nothing'}
  coordinator.relevance.memory.radial_sigma_fraction_of_range: {default: 0.5, description: 'sigma_r of eq. 39 = max_range_m * this'}
  coordinator.relevance.memory.angular_sigma_fraction_of_fov: {default: 0.2, description: 'sigma_theta of eq. 13 = sector_fov_deg * this (author''s implementation)'}
  coordinator.relevance.memory.increment: {default: 0.03, description: 'relevance added per update at full weight'}
  coordinator.relevance.memory.decay: {default: 0.999, description: 'factor applied to the whole map per update'}
  coordinator.relevance.memory.update_rate_hz: {default: 10.0, description: 'updates per second of sim time, so increments do not depend on tick rate'}
  coordinator.relevance.memory.suppress_threshold: {default: 1.0, description: 'a node whose relevance is at or above this is suppressed'}
  coordinator.relevance.memory.max_value: {default: 2.0, description: 'relevance is clamped here so that decay can release a region in bounded time'}
  coordinator.relevance.memory.query_radius_m: {default: 0.5, description: 'a node''s relevance is the maximum within this radius (object centroids often sit inside an occupied footprint that rays never enter)'}
  coordinator.relevance.memory.exempt_min_score: {default: null, description: 'nodes whose own score is at or above this are never suppressed'}
  coordinator.relevance.memory.suppress: {default: true, description: 'false: accumulate but withhold no node (baselines without relevance filtering)'}
  coordinator.relevance.detection.sector_fov_deg: {default: 70.0, description: 'width of the sector that accumulates relevance (thesis: 70 degrees); a parameter of the method, not the camera''s field of view (camera.hfov_deg)'}
  coordinator.relevance.detection.max_range_m: {default: 3.5, description: 'cells farther than this accumulate nothing'}
  coordinator.relevance.detection.radial_sigma_fraction_of_range: {default: 0.5, description: 'sigma_r of eq. 39 = max_range_m * this'}
  coordinator.relevance.detection.angular_sigma_fraction_of_fov: {default: 0.1, description: 'sigma_theta of eq. 13 = sector_fov_deg * this (author''s implementation)'}
  coordinator.relevance.detection.increment: {default: 0.015, description: 'relevance added per update at full weight'}
  coordinator.relevance.detection.decay: {default: 0.999, description: 'factor applied to the whole map per update'}
  coordinator.relevance.detection.update_rate_hz: {default: 10.0, description: 'updates per second of sim time, so increments do not depend on tick rate'}
  coordinator.relevance.detection.suppress_threshold: {default: 1.0, description: 'a node whose relevance is at or above this is suppressed'}
  coordinator.relevance.detection.max_value: {default: 2.0, description: 'relevance is clamped here so that decay can release a region in bounded time'}
  coordinator.relevance.detection.query_radius_m: {default: 0.5, description: 'a node''s relevance is the maximum within this radius (object centroids often sit inside an occupied footprint that rays never enter)'}
  coordinator.relevance.detection.exempt_min_score: {default: 0.8, description: 'nodes whose own score is at or above this are never suppressed'}
  coordinator.relevance.detection.suppress: {default: true, description: 'false: accumulate but withhold no node (baselines without relevance filtering)'}
  coordinator.costmap.inflation_radius_m: {default: 0.55, description: 'cost is 0 this far from an obstacle (Nav2 inflation layer default)'}
  coordinator.costmap.cost_scaling_factor_per_m: {default: 3.0, description: 'decay rate of the cost beyond the robot radius (Nav2''s cost_scaling_factor default)'}
  coordinator.fusion.variant: {default: all, description: 'Noisy-OR terms used (E4 ablation)'}
  coordinator.fusion.beta: {default: 0.6, description: 'exploration weight beta of eqs. 31, 32'}
  coordinator.fusion.alpha_prox: {default: 0.2, description: 'alpha_prox of eq. 27'}
  coordinator.fusion.r_prox_m: {default: 5.0, description: 'r_prox of eq. 27'}
  coordinator.fusion.r_cost_m: {default: 0.5, description: 'r_cost of eq. 28'}
  coordinator.fusion.sigma_cost_m: {default: 0.25, description: 'sigma_c of eq. 29 (author''s code: r_cost / 2)'}
  coordinator.fusion.lambda_cost: {default: 1.0, description: 'lambda_cost of eq. 30'}
  coordinator.fusion.min_cost_weight: {default: 0.3, description: 'floor of eq. 30'}
  coordinator.fusion.lambda_det: {default: 1.0, description: 'lambda_det of eq. 34'}
  coordinator.fusion.lambda_map: {default: 1.0, description: 'lambda_map of eq. 34'}
  coordinator.fusion.lambda_mem: {default: 1.0, description: 'lambda_mem of eq. 34'}
  coordinator.fusion.r_value_m: {default: 1.0, description: 'r_v of eq. 35 (author''s code)'}
  coordinator.fusion.sigma_mem_m: {default: 0.5, description: 'sigma_m of eq. 37'}
  coordinator.fusion.memory_cutoff_sigmas: {default: 3.0, description: 'eq. 37 sums over memory nodes within this many sigma_m of the detection'}
  coordinator.detection.soft_threshold: {default: 0.6, description: 'candidate threshold on s_fused'}
  coordinator.detection.hard_threshold: {default: 0.8, description: 'confirmation threshold on s_fused'}
  coordinator.detection.sustained_s: {default: 1.0, description: 'a candidate must stay above soft this long'}
  coordinator.detection.max_gap_s: {default: 1.0, description: 'a track not observed for this long is no longer ''currently detected'''}
  coordinator.detection.match_radius_m: {default: 0.5, description: 'observations this close join the same track'}
  coordinator.detection.verify_timeout_s: {default: 2.0, description: 'time after realignment to receive a detection at the hard threshold'}
  coordinator.detection.verify_radius_m: {default: 1.0, description: 'verifying observations must lie this close'}
  coordinator.detection.max_attempts: {default: 2, description: 'approach attempts per track; a rejected track needs s_fused >= hard to retry'}
  coordinator.detection.verification: {default: true, description: 'two-stage confirmation (thesis 5.4): after the approach, a fresh detection at the hard threshold; false: declared found on arrival, single-stage as in VLFM'}
  coordinator.detection.max_tracks: {default: 1000, description: 'past this many tracks in a task the weakest dormant, never-approached ones are dropped (docs/concepts.md, ''Detection tracks''); the only track rule that can change a decision'}
  coordinator.behavior.approach_min_distance_m: {default: 0.5, description: 'ApproachPoseAdjustor ring, inner'}
  coordinator.behavior.approach_max_distance_m: {default: 0.8, description: 'ApproachPoseAdjustor ring, outer: the success radius (1.0 m) less the navigation goal tolerance (0.15 m) and a margin'}
  coordinator.behavior.approach_los_ignore_m: {default: 0.4, description: 'line-of-sight checks ignore this much next to an object (its own footprint)'}
  coordinator.behavior.exploration_approach_radius_m: {default: 1.5, description: 'a frontier goal moves at most this far to a safe cell (author''s code)'}
  coordinator.behavior.realign_tolerance_rad: {default: 0.1, description: 'no realignment spin below this error'}
  coordinator.behavior.observe_half_range_rad: {default: 0.523, description: 'observation spin covers at least +-this'}
  coordinator.behavior.sight_horizon_m: {default: 7.0, description: 'unobserved nodes this close are observed by spinning'}
  coordinator.behavior.spin_min_travel_m: {default: 1.0, description: 'no new observation spin until the base moved this far (author''s code)'}
  coordinator.behavior.max_spin_step_rad: {default: 2.0943951023931953, description: 'long spins are split into steps no larger than this, so no step is ambiguous'}
  coordinator.behavior.blacklist_radius_m: {default: 0.5, description: 'nodes near a goal already reached or failed are not chosen again'}
  coordinator.behavior.no_nodes_grace_s: {default: 2.0, description: '''no frontiers and no memory nodes'' must hold this long to end a task'}
  coordinator.behavior.goto_timeout_s: {default: 120.0, description: 'a goto without a reply counts as failed'}
  coordinator.behavior.spin_timeout_s: {default: 30.0, description: 'a spin without a reply counts as failed'}
  coordinator.behavior.nav_goto_timeout_s: {default: 60.0, description: 'time limit the navigation is given for one goal (sent with the request); below goto_timeout_s so the navigation, not the core, ends a slow goal'}
  coordinator.behavior.nav_spin_timeout_s: {default: 20.0, description: 'time limit the navigation is given for one spin'}
  coordinator.behavior.replan_period_s: {default: 1.0, description: 'how often a running exploration goal is reviewed'}
  coordinator.behavior.switch_hysteresis: {default: 0.25, description: 'switch exploration goal only for a node scoring this much (relative) more'}
  coordinator.behavior.memory_query_period_s: {default: 2.0, description: 'period of memory queries during a task'}
  coordinator.behavior.top_k: {default: 10, description: 'memory retrieval top-k (DESIGN.md section 6)'}
  coordinator.behavior.default_time_limit_s: {default: 300.0, description: 'time limit when a task names none'}
  status_rate_hz: {default: 2.0, description: 'search/status publications per second'}
  maps_rate_hz: {default: 1.0, description: 'search/map and search/nodes publications per second while a search runs, for viewers; 0: off'}
  nav_wall_factor: {default: 4.0, description: 'a nav request waits this many times its sim-time timeout in wall seconds, plus 10 s (a paced sim runs slower than real time)'}
  memory_timeout_s: {default: 5.0, description: 'how long a memory query may take before it is given up'}
  result_settle_s: {default: 2.0, description: 'wall seconds a finished search waits for its cancelled navigation to report the path it drove'}
  coordinator.fleet.enabled: {default: false, description: 'claim exploration goals on sage/<robot>/fleet/claim, skip other robots'' claims and end a search another robot found (sage/<robot>/fleet/found); false: a robot searches alone, as before'}
  coordinator.fleet.claim_radius_m: {default: 1.5, description: 'frontier and memory nodes this close to another robot''s live claim are not chosen (our choice: about a frontier cluster''s size, so neighbouring frontiers of one opening go too)'}
  coordinator.fleet.claim_ttl_s: {default: 3.0, description: 'how long a receiver keeps a claim it has not heard renewed (sent with each claim)'}
  coordinator.fleet.claim_period_s: {default: 1.0, description: 'a live claim is sent again this often (sim seconds); must be below claim_ttl_s'}
  coordinator.fleet.frame_id: {default: fleet, description: 'name of the common frame claims and finds are exchanged in; others are refused'}
  coordinator.fleet.map_from_robot: {default: [0.0, 0.0, 0.0], description: 'x_m, y_m, yaw_deg of this robot''s map frame in the common frame (identity: one shared map); the same triple as the memory''s fleet.map_from_robot.<robot>'}

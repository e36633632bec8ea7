service: sim
description: >-
  The built-in simulator (DESIGN.md section 5): a generated or loaded home rendered by ray casting
  (RGB, depth, instance ids), a 2D lidar feeding a log-odds occupancy mapper (the SLAM map), a
  differential-drive base that serves navigate_to_pose and spin on that map, and the scene's ground
  truth for evaluation. A robot bridge or another simulator replaces it by publishing the same messages.
inputs:
  - name: similarity
    key: sage/<robot>/scorer/similarity
    message: sage.Similarity
    description: 'header stamps of the frames scored; while pacing.follow lists it, sim time waits for it (clock.py)'
  - name: detections
    key: sage/<robot>/detector/nodes
    message: sage.NodeArray
    description: 'header stamps of the frames detected; while pacing.follow lists it, sim time waits for it (clock.py)'
outputs:
  - name: rgbd
    key: sage/<robot>/sensors/rgbd
    message: sage.RGBDFrame
    description: RGB uint8, depth float32 metres (0 no return), K, camera pose in the map frame, and the simulator's instance ids as truth, at sim.camera.rate_hz
  - name: occupancy
    key: sage/<robot>/map/occupancy
    message: sage.OccupancyGrid
    description: the SLAM map (int8 -1 unknown, 0 free, 100 occupied) at sim.mapping.resolution_m, at sim.mapping.rate_hz
  - name: pose
    key: sage/<robot>/state/pose
    message: sage.PoseStamped
    description: the base pose in the map frame, at pose_rate_hz
  - name: compressed
    key: sage/<robot>/sensors/rgbd_compressed
    message: sage.CompressedRGBDFrame
    description: the same frames with lossless depth (uint16 mm) and PNG or JPEG colour, for a remote memory, at compressed_rate_hz (off by default)
queryables:
  - name: goto
    key: sage/<robot>/nav/goto
    request: sage.NavGoal
    reply: sage.NavResult
    description: 'drive to (x, y), then turn to yaw if given; replies succeeded, failed with a reason, timeout or canceled'
  - name: spin
    key: sage/<robot>/nav/spin
    request: sage.NavSpin
    reply: sage.NavResult
    description: turn in place by angle_rad
  - name: cancel
    key: sage/<robot>/nav/cancel
    request: sage.NavCancel
    reply: sage.Ack
    description: 'cancel the goto or spin started by request_id (its reply then says canceled)'
config:
  sim.camera.width_px: {default: 320, description: 'image width'}
  sim.camera.height_px: {default: 240, description: 'image height'}
  sim.camera.hfov_deg: {default: 79.0, description: 'horizontal field of view (square pixels)'}
  sim.camera.mount_height_m: {default: 0.88, description: 'optical centre above the floor'}
  sim.camera.forward_offset_m: {default: 0.0, description: 'optical centre ahead of the base centre'}
  sim.camera.max_depth_m: {default: 10.0, description: 'depth beyond reads 0 (no return)'}
  sim.camera.depth_noise_std_at_1m_m: {default: 0.0, description: 'Gaussian depth noise std at 1 m, growing with depth squared'}
  sim.camera.rate_hz: {default: 10.0, description: 'frames per second of sim time that drivers render'}
  sim.lidar.num_beams: {default: 360, description: 'beams over 360 degrees'}
  sim.lidar.max_range_m: {default: 10.0, description: 'longest return'}
  sim.lidar.mount_height_m: {default: 0.25, description: 'scan plane above the floor'}
  sim.lidar.range_noise_std_m: {default: 0.0, description: 'Gaussian range noise'}
  sim.mapping.resolution_m: {default: 0.05, description: 'cell size of the SLAM map'}
  sim.mapping.rate_hz: {default: 2.0, description: 'scans integrated per second of sim time; 0: only update_map()'}
  sim.mapping.margin_m: {default: 1.0, description: 'map extent beyond the scene bounds'}
  sim.mapping.log_odds_hit: {default: 0.85, description: 'added to the cell of a return'}
  sim.mapping.log_odds_miss: {default: -0.4, description: 'added to cells a beam passes through'}
  sim.mapping.log_odds_min: {default: -2.0, description: 'clamp: how sure a cell can be of being free'}
  sim.mapping.log_odds_max: {default: 3.5, description: 'clamp: how sure a cell can be of being occupied'}
  sim.mapping.occupied_above_p: {default: 0.65, description: 'occupancy probability above which a cell reads 100'}
  sim.mapping.free_below_p: {default: 0.45, description: 'occupancy probability below which a cell reads 0'}
  sim.mapping.pose_noise_std_m: {default: 0.0, description: 'position noise of the pose each scan is put at'}
  sim.mapping.pose_noise_std_rad: {default: 0.0, description: 'heading noise of the pose each scan is put at'}
  sim.base.radius_m: {default: 0.18, description: 'radius of the base''s disc'}
  sim.base.body_height_m: {default: 1.0, description: 'geometry below this height collides with the base'}
  sim.base.ground_clearance_m: {default: 0.03, description: 'geometry entirely below this height (rugs, mats, thresholds) is driven over'}
  sim.base.max_linear_speed_mps: {default: 0.5, description: 'forward speed limit'}
  sim.base.max_angular_speed_radps: {default: 1.5, description: 'turn rate limit'}
  sim.base.control_period_s: {default: 0.05, description: 'longest integration and collision-check sub-step'}
  sim.navigation.lethal_padding_m: {default: 0.05, description: 'added to the base radius for the lethal zone'}
  sim.navigation.path_cost_radius_m: {default: 0.55, description: 'clearance beyond which a cell costs what free space costs'}
  sim.navigation.path_cost_decay_per_m: {default: 6.0, description: 'exponential decay rate of the extra cost per metre near obstacles'}
  sim.navigation.path_cost_weight: {default: 6.0, description: 'extra cost per metre right at the lethal zone, relative to free space'}
  sim.navigation.unknown_traversable: {default: true, description: 'plan through unknown cells (Nav2 allow_unknown) at unknown_cost'}
  sim.navigation.unknown_cost: {default: 2.0, description: 'cost per metre of unknown cells relative to free ones'}
  sim.navigation.planner_goal_tolerance_m: {default: 0.5, description: 'a goal in an obstacle moves to the nearest reachable cell this close'}
  sim.navigation.xy_goal_tolerance_m: {default: 0.15, description: 'goal reached when the base is this close'}
  sim.navigation.yaw_goal_tolerance_rad: {default: 0.1, description: 'goal yaw reached within this'}
  sim.navigation.lookahead_m: {default: 0.4, description: 'distance of the point the controller steers at'}
  sim.navigation.rotate_in_place_above_rad: {default: 0.7, description: 'turn in place when the heading error exceeds this'}
  sim.navigation.heading_gain_per_s: {default: 2.5, description: 'turn rate per radian of heading error'}
  sim.navigation.slowdown_distance_m: {default: 0.5, description: 'speed falls linearly within this distance of the goal'}
  sim.navigation.replan_period_s: {default: 5.0, description: 'replan on a changed map at most this often (a blocked path replans at once)'}
  sim.navigation.blocked_timeout_s: {default: 3.0, description: 'fail ''blocked'' after the base could not move for this long'}
  sim.navigation.default_goto_timeout_s: {default: 60.0, description: 'goto timeout when the request gives none'}
  sim.navigation.default_spin_timeout_s: {default: 20.0, description: 'spin timeout when the request gives none'}
  sim.ground_truth.resolution_m: {default: 0.05, description: 'cell size of the ground-truth grid'}
  sim.ground_truth.success_distance_m: {default: 1.0, description: 'success: the base this close to the target''s footprint'}
  sim.ground_truth.margin_m: {default: 1.0, description: 'grid extent beyond the scene bounds'}
  sim.ground_truth.walkable_categories: {default: [rug], description: 'floor coverings: the base drives over objects of these categories (they are still rendered, seen and searchable, never obstacles)'}
  sim.start_pose: {default: null, description: '(x_m, y_m, yaw_rad) at reset; null: seeded random'}
  sim.raycast_threads: {default: 1, description: 'Open3D ray-casting threads; 0: all cores (fastest alone, wasteful beside other services)'}
  sim.renderer: {default: raycast, description: 'camera backend: raycast (Open3D, the reference) or raster (OpenGL on the CPU through Mesa''s llvmpipe; the same images within the parity bounds of docs/simulator.md, several times faster)'}
  scene_dir: {default: null, description: 'scene directory; None: `sage run sim` generates the home of scene_seed'}
  scene_seed: {default: 0, description: 'seed of the home `sage run sim` generates when scene_dir is None'}
  seed: {default: 0, description: 'seed of the start pose and the sensor noise'}
  time_scale: {default: 1.0, description: 'sim seconds per wall second, at most (see pacing)'}
  pacing.follow: {default: [scorer/similarity, detector/nodes], description: 'keys whose header stamps pace the clock; []: wall-clock time only'}
  pacing.max_lead_s: {default: 1.0, description: 'sim seconds the clock may lead the slowest live followed stream'}
  pacing.stale_after_s: {default: 5.0, description: 'wall seconds of silence after which a followed stream is not waited for'}
  step_rate_hz: {default: 20.0, description: 'motion integration ticks per wall second'}
  pose_rate_hz: {default: 10.0, description: 'base pose publications per sim second'}
  publish_truth: {default: true, description: 'attach instance ids for the sim perception backends'}
  compressed_rate_hz: {default: 0.0, description: 'also publish sensors/rgbd_compressed (lossless depth) this often per sim second, for a remote memory; 0: off'}
  compressed_rgb_codec: {default: png, description: 'png (lossless), jpeg or raw'}
  nav_poll_s: {default: 0.02, description: 'how often a pending nav request checks its action'}

  fleet.robots: {default: [], description: 'robot ids one simulator serves in one home on one clock, each on its own sage/<id>/... keys; []: robot_id alone'}
  fleet.start_poses: {default: {}, description: 'per robot id: (x_m, y_m, yaw_rad) at reset; robots not listed: seeded random'}
  fleet.start_separation_m: {default: 1.0, description: 'least distance between the seeded start poses of two robots'}
  fleet.start_within_m: {default: null, description: 'seeded start poses of the robots after the first lie at most this far along a navigable path from the first robot''s (one start region); null: anywhere in the home'}
  fleet.body_height_m: {default: 1.0, description: 'height of the upright cylinder (the base''s radius) that other robots see'}
  fleet.body_color_rgb: {default: [0.25, 0.25, 0.28], description: 'its colour in other robots'' cameras (linear RGB in [0, 1])'}

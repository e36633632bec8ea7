service: robot-double
description: >-
  The ROS 2 robot double (src/sage/ros2/robot_double.py): the built-in simulator published as a ROS 2 robot
  over Zenoh (rmw_zenoh or zenoh-bridge-ros2dds keys, CDR): colour and depth images, CameraInfo, /tf,
  /tf_static, /map, /odom, /clock, and Nav2's navigate_to_pose and spin actions on the simulated base.
  Its ROS topics and actions are configured below (topics.*), not listed as SAGE ports; the bridge
  (ros2-bridge) turns them into the SAGE streams the simulator service would publish.
inputs:
  - name: similarity
    key: sage/<robot>/scorer/similarity
    message: sage.Similarity
    description: 'header stamps of the frames scored; while pacing.follow lists it, sim time waits for it'
  - name: detections
    key: sage/<robot>/detector/nodes
    message: sage.NodeArray
    description: 'header stamps of the frames detected; while pacing.follow lists it, sim time waits for it'
outputs: []
config:
  sim.camera.width_px: {default: 320, description: "image width"}
  sim.camera.height_px: {default: 240, description: "image height"}
  sim.camera.hfov_deg: {default: 79.0, description: "horizontal field of view (square pixels)"}
  sim.camera.mount_height_m: {default: 0.88, description: "optical centre above the floor"}
  sim.camera.forward_offset_m: {default: 0.0, description: "optical centre ahead of the base centre"}
  sim.camera.max_depth_m: {default: 10.0, description: "depth beyond reads 0 (no return)"}
  sim.camera.depth_noise_std_at_1m_m: {default: 0.0, description: "Gaussian depth noise std at 1 m, growing with depth squared"}
  sim.camera.rate_hz: {default: 10.0, description: "frames per second of sim time that drivers render"}
  sim.lidar.num_beams: {default: 360, description: "beams over 360 degrees"}
  sim.lidar.max_range_m: {default: 10.0, description: "longest return"}
  sim.lidar.mount_height_m: {default: 0.25, description: "scan plane above the floor"}
  sim.lidar.range_noise_std_m: {default: 0.0, description: "Gaussian range noise"}
  sim.mapping.resolution_m: {default: 0.05, description: "cell size of the SLAM map"}
  sim.mapping.rate_hz: {default: 2.0, description: "scans integrated per second of sim time; 0: only update_map()"}
  sim.mapping.margin_m: {default: 1.0, description: "map extent beyond the scene bounds"}
  sim.mapping.log_odds_hit: {default: 0.85, description: "added to the cell of a return"}
  sim.mapping.log_odds_miss: {default: -0.4, description: "added to cells a beam passes through"}
  sim.mapping.log_odds_min: {default: -2.0, description: "clamp: how sure a cell can be of being free"}
  sim.mapping.log_odds_max: {default: 3.5, description: "clamp: how sure a cell can be of being occupied"}
  sim.mapping.occupied_above_p: {default: 0.65, description: "occupancy probability above which a cell reads 100"}
  sim.mapping.free_below_p: {default: 0.45, description: "occupancy probability below which a cell reads 0"}
  sim.mapping.pose_noise_std_m: {default: 0.0, description: "position noise of the pose each scan is put at"}
  sim.mapping.pose_noise_std_rad: {default: 0.0, description: "heading noise of the pose each scan is put at"}
  sim.base.radius_m: {default: 0.18, description: "radius of the base's disc"}
  sim.base.body_height_m: {default: 1.0, description: "geometry below this height collides with the base"}
  sim.base.ground_clearance_m: {default: 0.03, description: "geometry entirely below this height (rugs, mats, thresholds) is driven over"}
  sim.base.max_linear_speed_mps: {default: 0.5, description: "forward speed limit"}
  sim.base.max_angular_speed_radps: {default: 1.5, description: "turn rate limit"}
  sim.base.control_period_s: {default: 0.05, description: "longest integration and collision-check sub-step"}
  sim.navigation.lethal_padding_m: {default: 0.05, description: "added to the base radius for the lethal zone"}
  sim.navigation.path_cost_radius_m: {default: 0.55, description: "clearance beyond which a cell costs what free space costs"}
  sim.navigation.path_cost_decay_per_m: {default: 6.0, description: "exponential decay rate of the extra cost per metre near obstacles"}
  sim.navigation.path_cost_weight: {default: 6.0, description: "extra cost per metre right at the lethal zone, relative to free space"}
  sim.navigation.unknown_traversable: {default: true, description: "plan through unknown cells (Nav2 allow_unknown) at unknown_cost"}
  sim.navigation.unknown_cost: {default: 2.0, description: "cost per metre of unknown cells relative to free ones"}
  sim.navigation.planner_goal_tolerance_m: {default: 0.5, description: "a goal in an obstacle moves to the nearest reachable cell this close"}
  sim.navigation.xy_goal_tolerance_m: {default: 0.15, description: "goal reached when the base is this close"}
  sim.navigation.yaw_goal_tolerance_rad: {default: 0.1, description: "goal yaw reached within this"}
  sim.navigation.lookahead_m: {default: 0.4, description: "distance of the point the controller steers at"}
  sim.navigation.rotate_in_place_above_rad: {default: 0.7, description: "turn in place when the heading error exceeds this"}
  sim.navigation.heading_gain_per_s: {default: 2.5, description: "turn rate per radian of heading error"}
  sim.navigation.slowdown_distance_m: {default: 0.5, description: "speed falls linearly within this distance of the goal"}
  sim.navigation.replan_period_s: {default: 5.0, description: "replan on a changed map at most this often (a blocked path replans at once)"}
  sim.navigation.blocked_timeout_s: {default: 3.0, description: "fail 'blocked' after the base could not move for this long"}
  sim.navigation.default_goto_timeout_s: {default: 60.0, description: "goto timeout when the request gives none"}
  sim.navigation.default_spin_timeout_s: {default: 20.0, description: "spin timeout when the request gives none"}
  sim.ground_truth.resolution_m: {default: 0.05, description: "cell size of the ground-truth grid"}
  sim.ground_truth.success_distance_m: {default: 1.0, description: "success: the base this close to the target's footprint"}
  sim.ground_truth.margin_m: {default: 1.0, description: "grid extent beyond the scene bounds"}
  sim.ground_truth.walkable_categories: {default: ["rug"], description: "floor coverings: the base drives over objects of these categories (they are still rendered, seen and searchable, never obstacles)"}
  sim.start_pose: {default: null, description: "(x_m, y_m, yaw_rad) at reset; null: seeded random"}
  sim.raycast_threads: {default: 1, description: "Open3D ray-casting threads; 0: all cores (fastest alone, wasteful beside other services)"}
  sim.renderer: {default: "raycast", description: "camera backend: raycast (Open3D, the reference) or raster (OpenGL on the CPU through Mesa's llvmpipe; the same images within the parity bounds of docs/simulator.md, several times faster)"}
  scene_dir: {default: null, description: "scene directory; None: the generated home of scene_seed"}
  scene_seed: {default: 0, description: "seed of the home generated when scene_dir is None"}
  seed: {default: 0, description: "seed of the start pose and the sensor noise"}
  time_scale: {default: 1.0, description: "sim seconds per wall second, at most (see pacing)"}
  pacing.follow: {default: ["scorer/similarity", "detector/nodes"], description: "keys whose header stamps pace the clock; []: wall-clock time only"}
  pacing.max_lead_s: {default: 1.0, description: "sim seconds the clock may lead the slowest live followed stream"}
  pacing.stale_after_s: {default: 5.0, description: "wall seconds of silence after which a followed stream is not waited for"}
  step_rate_hz: {default: 20.0, description: "motion integration ticks per wall second"}
  pose_rate_hz: {default: 20.0, description: "/tf and /odom publications per sim second"}
  tf_static_period_s: {default: 2.0, description: "/tf_static is sent again this often (sim s), for late joiners"}
  depth_encoding: {default: "16UC1", description: "16UC1 (uint16 millimetres, like a RealSense) or 32FC1 (float metres)"}
  publish_truth: {default: true, description: "publish the instance-segmentation image and labels the sim perception models need"}
  feedback_rate_hz: {default: 5.0, description: "action feedback per wall second while a goal runs"}
  nav_poll_s: {default: 0.02, description: "how often a running goal checks its sim action"}
  ros.convention: {default: "rmw_zenoh", description: "rmw_zenoh (ROS 2 on Zenoh) or ros2dds (zenoh-bridge-ros2dds)"}
  ros.domain_id: {default: 0, description: "ROS_DOMAIN_ID"}
  ros.namespace: {default: "", description: "ROS namespace of the robot, e.g. /robot1"}
  ros.node_name: {default: "sage_robot_double", description: "ROS node name"}
  topics.color: {default: "/camera/color/image_raw", description: "colour image (sensor_msgs/Image rgb8)"}
  topics.color_info: {default: "/camera/color/camera_info", description: "colour CameraInfo (ROS principal point: ours minus half a pixel)"}
  topics.depth: {default: "/camera/aligned_depth_to_color/image_raw", description: "depth registered to the colour camera (Image, depth_encoding), same stamp as the colour image"}
  topics.tf: {default: "/tf", description: "map -> odom (identity) and odom -> base_link, at pose_rate_hz"}
  topics.tf_static: {default: "/tf_static", description: "base_link -> camera optical frame, every tf_static_period_s"}
  topics.map: {default: "/map", description: "the SLAM map (nav_msgs/OccupancyGrid) at sim.mapping.rate_hz (at least 0.5 Hz)"}
  topics.odom: {default: "/odom", description: "nav_msgs/Odometry in odom, at pose_rate_hz"}
  topics.clock: {default: "/clock", description: "sim time (rosgraph_msgs/Clock) every step"}
  topics.instance_ids: {default: "/camera/instance_segmentation/image_raw", description: "instance ids per pixel (Image 32SC1, 0 none) for the sim perception models, while publish_truth"}
  topics.instance_labels: {default: "/camera/instance_segmentation/labels", description: "std_msgs/String JSON {stamp, categories, room_type} of each instance image, while publish_truth"}
  topics.navigate_to_pose: {default: "navigate_to_pose", description: "Nav2 NavigateToPose action served on the simulated base"}
  topics.spin: {default: "spin", description: "Nav2 Spin action served on the simulated base"}
  frames.map: {default: "map", description: "map frame (REP-105)"}
  frames.odom: {default: "odom", description: "odometry frame (REP-105)"}
  frames.base: {default: "base_link", description: "base frame (REP-105)"}
  frames.camera: {default: "camera_color_optical_frame", description: "optical frame of the colour camera (x right, y down, z forward); depth is registered to it"}

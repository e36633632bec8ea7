service: ros2-bridge
description: >-
  A ROS 2 robot in the simulator's place: colour, depth, camera info, TF and the map read from ROS 2
  topics on Zenoh (rmw_zenoh or zenoh-bridge-ros2dds keys, CDR payloads, no ROS installation), turned
  into our RGB-D frames, base poses and occupancy grids; nav/goto, nav/spin and nav/cancel served by
  Nav2's NavigateToPose and Spin actions; graph nodes, the found target, search status and results
  published back to ROS, and searches started from a ROS topic.
inputs:
  - name: status
    key: sage/<robot>/search/status
    message: sage.SearchStatus
    description: republished as JSON on topics.status; an ended search's result is fetched and published on topics.search_result
  - name: detections
    key: sage/<robot>/detector/nodes
    message: sage.NodeArray
    description: detection graph nodes, republished as visualization_msgs/MarkerArray on topics.markers (namespaces detector/*)
  - name: search_nodes
    key: sage/<robot>/search/nodes
    message: sage.NodeArray
    description: the search's weighed frontier and memory candidates and detection tracks, as markers on topics.markers (namespaces search/*)
  - name: search_map
    key: sage/<robot>/search/map
    message: sage.SearchMap
    description: the running search's value map, republished as nav_msgs/OccupancyGrid on topics.value_map
outputs:
  - name: rgbd
    key: sage/<robot>/sensors/rgbd
    message: sage.RGBDFrame
    description: 'synchronised colour (uint8 RGB) and depth (float32 m, 0 no return), K with our principal point, camera pose TF map <- frames.camera at the colour stamp'
  - name: occupancy
    key: sage/<robot>/map/occupancy
    message: sage.OccupancyGrid
    description: topics.map converted (axis-aligned, -1 unknown, 0..100), once per new map
  - name: pose
    key: sage/<robot>/state/pose
    message: sage.PoseStamped
    description: the base pose (TF map <- frames.base, or odometry composed with TF) at pose_rate_hz, once per new stamp
queryables:
  - name: goto
    key: sage/<robot>/nav/goto
    request: sage.NavGoal
    reply: sage.NavResult
    description: 'Nav2 NavigateToPose to (x, y, yaw); replies succeeded, failed with Nav2''s error code, timeout (cancelled after timeout_s) or canceled'
  - name: spin
    key: sage/<robot>/nav/spin
    request: sage.NavSpin
    reply: sage.NavResult
    description: Nav2 Spin by angle_rad with timeout_s as its time allowance
  - name: cancel
    key: sage/<robot>/nav/cancel
    request: sage.NavCancel
    reply: sage.Ack
    description: 'cancel the Nav2 goal started by request_id (its reply then says canceled)'
uses:
  - name: search_start
    key: sage/<robot>/search/start
    request: sage.SearchRequest
    reply: sage.SearchAccepted
    description: a search requested on topics.search_request
  - name: search_result
    key: sage/<robot>/search/result
    request: sage.TaskRef
    reply: sage.SearchResult
    description: the result of an ended search, for topics.search_result and the target marker
config:
  ros.convention: {default: "rmw_zenoh", description: 'rmw_zenoh (ROS 2 on Zenoh itself) or ros2dds (zenoh-bridge-ros2dds in front of DDS)'}
  ros.domain_id: {default: 0, description: 'ROS_DOMAIN_ID of the robot'}
  ros.namespace: {default: "", description: 'namespace relative names resolve in'}
  ros.node_name: {default: "sage_ros2_bridge", description: 'the bridge''s ROS node name'}
  topics.color: {default: "/camera/color/image_raw", description: 'sensor_msgs/Image colour (rgb8, bgr8, rgba8, bgra8, mono8)'}
  topics.depth: {default: "/camera/aligned_depth_to_color/image_raw", description: 'sensor_msgs/Image depth aligned to colour (16UC1 mm, 32FC1 m)'}
  topics.camera_info: {default: "/camera/color/camera_info", description: 'sensor_msgs/CameraInfo of the colour camera'}
  topics.tf: {default: "/tf", description: 'tf2_msgs/TFMessage, dynamic transforms'}
  topics.tf_static: {default: "/tf_static", description: 'tf2_msgs/TFMessage, static transforms'}
  topics.map: {default: "/map", description: 'nav_msgs/OccupancyGrid of the SLAM or map server'}
  topics.odom: {default: "/odom", description: 'nav_msgs/Odometry (read only when pose_source is odom)'}
  topics.instance_ids: {default: "/camera/instance_segmentation/image_raw", description: 'sensor_msgs/Image 32SC1 instance ids (read only with truth)'}
  topics.instance_labels: {default: "/camera/instance_segmentation/labels", description: 'std_msgs/String JSON labels of the ids (read only with truth)'}
  topics.markers: {default: "/sage/markers", description: 'out: visualization_msgs/MarkerArray of graph nodes and the target'}
  topics.value_map: {default: "/sage/value_map", description: 'out: nav_msgs/OccupancyGrid, the running search''s value map (0..100, -1 where never observed)'}
  topics.status: {default: "/sage/status", description: 'out: std_msgs/String, each search status as JSON'}
  topics.search_request: {default: "/sage/search", description: 'in: std_msgs/String, a prompt or a JSON search request'}
  topics.search_result: {default: "/sage/search_result", description: 'out: std_msgs/String, each search result as JSON'}
  frames.map: {default: "map", description: 'the global frame our map frame is'}
  frames.base: {default: "base_link", description: 'the robot base'}
  frames.camera: {default: "camera_color_optical_frame", description: 'the colour camera''s optical frame (x right, y down, z forward); images in another frame are refused'}
  actions.navigate_to_pose: {default: "navigate_to_pose", description: 'nav2_msgs/NavigateToPose action'}
  actions.spin: {default: "spin", description: 'nav2_msgs/Spin action'}
  actions.behavior_tree: {default: "", description: 'NavigateToPose behavior_tree; empty: Nav2''s default'}
  actions.send_goal_timeout_s: {default: 5.0, description: 'wait for Nav2 to accept a goal'}
  actions.cancel_timeout_s: {default: 5.0, description: 'wait for Nav2 to answer a cancel'}
  actions.result_grace_s: {default: 5.0, description: 'wait for the result after a cancel (timeout, preemption)'}
  camera.color_transport: {default: "raw", description: 'raw: sensor_msgs/Image on topics.color; compressed: CompressedImage on <color>/compressed'}
  camera.rectified: {default: false, description: 'images are rectified (image_rect): intrinsics from P, distortion ignored'}
  camera.ignore_distortion: {default: false, description: 'accept unrectified images with non-zero distortion (warned once): lifted points are off by the distortion'}
  sync.slop_s: {default: 0.05, description: 'largest stamp difference of a matched set'}
  sync.queue_size: {default: 10, description: 'unmatched messages kept per stream'}
  sync.tf_wait_s: {default: 0.5, description: 'wall seconds a matched frame waits for TF at its stamp'}
  tf.cache_s: {default: 10.0, description: 'dynamic transforms kept behind the newest'}
  tf.extrapolation_s: {default: 0.1, description: 'a lookup this far outside the buffered stamps uses the end one'}
  tf.max_frames: {default: 1000, description: 'most frames the tree holds'}
  pose_source: {default: "tf", description: 'base pose from TF map <- base, or from Odometry composed with TF map <- odom'}
  truth: {default: false, description: 'attach a simulator''s instance ids and labels (robot double, Isaac Sim) to frames for the sim perception backends; a real robot has none'}
  frame_rate_hz: {default: 30.0, description: 'how often matched frames go out'}
  pose_rate_hz: {default: 10.0, description: 'base pose publications per second'}
  marker_scale_m: {default: 0.25, description: 'diameter of a graph-node sphere'}
  search_queue: {default: 4, description: 'searches from ROS waiting to run, at most'}

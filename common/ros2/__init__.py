"""ROS 2 over Zenoh without a ROS installation: CDR types, RIHS01 type hashes, the key conventions of
``rmw_zenoh`` and ``zenoh-bridge-ros2dds``, and a small node with publishers, subscribers, services and
the action protocol (docs/robot.md, "ROS 2 wire formats")."""

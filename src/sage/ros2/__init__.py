"""ROS 2 on the SAGE side of the bridge: the robot double (the simulator as a ROS 2 robot with Nav2) and
ROS 2 bags (record from Zenoh, replay onto it). The wire layer is :mod:`sage.common.ros2`; the bridge
service is :mod:`sage.services.ros2_bridge`; docs/robot.md explains all three."""

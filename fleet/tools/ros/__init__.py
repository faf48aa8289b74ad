"""The fleet at the edge of ROS 2 (docs/ros2.md): a run mirrored as standard ROS 2 messages, a gateway
that lets a world served over ROS 2 take the simulator's place on the bus, the simulator served as such
a world, and logs written as rosbag2.

``messages`` turns wire messages into ROS 2 messages as plain trees and reads ROS 2 messages back (no
ROS import: the rosbag2 export runs without rclpy); ``dds`` is the one module that imports rclpy;
``mirror`` is the tap of ``fleet run --ros``, ``gateway`` the simulator's stand-in of ``sim.world:
ros``, ``sim`` the world of ``fleet ros-sim``, ``export`` the body of ``fleet export --rosbag2``.
"""

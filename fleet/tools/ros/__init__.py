"""The fleet at the edge of ROS 2 (docs/ros2.md): a run mirrored as standard ROS 2 messages, a gateway
that lets a world served over ROS 2 take the simulator's place on the bus, the simulator served as such
a world, and logs written as rosbag2.

``messages`` turns wire messages into ROS 2 messages as plain trees and reads ROS 2 messages back, and
``translate`` says which wire message becomes which topic's (neither imports ROS: the rosbag2 export
runs without rclpy); ``inputs`` keeps a robot's newest ROS 2 inputs and whether they are late; ``dds``
is the one module that imports rclpy; ``mirror`` is the tap of ``fleet run --ros``, ``gateway`` the
simulator's stand-in of ``sim.world: ros``, ``sim`` the world of ``fleet ros-sim``, ``export`` the
rosbag2 writer of ``fleet export --rosbag2``; ``commands`` holds the two commands' bodies.
"""

"""Standalone ROS 2 runtime over Eclipse Cyclone DDS (used where rclpy is not installed).

Import :mod:`collidability_ros.runtime` (the facade) rather than this package;
:mod:`collidability_ros.runtime.dds.rclpy` is the rclpy-shaped entry point.
"""

__all__: list[str] = []

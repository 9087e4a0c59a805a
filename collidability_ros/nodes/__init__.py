"""The ROS 2 nodes: thin wrappers of the core, written once against rclpy's API.

``obstacle_tracker``, ``redundancy_controller`` and ``simulated_plant`` (and the recorder and
replay of the MCAP work) import ROS through :mod:`collidability_ros.runtime` only.
"""

__all__: list[str] = []

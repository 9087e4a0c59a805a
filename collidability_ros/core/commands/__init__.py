"""What the end effector is asked to do.

Reference trajectories, live (MoveIt Servo style) commands and the joint command
interfaces of ros2_control.
"""

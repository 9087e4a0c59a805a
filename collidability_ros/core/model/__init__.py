"""The robot and its world.

The description files, the Pinocchio model with its link ellipsoids and their fit, the
real collision geometry, joint limits, and the obstacle spheres with their tracker.
"""

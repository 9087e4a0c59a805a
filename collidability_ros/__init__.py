"""collidability_ros: obstacle avoidance for redundant arms with the collidability measure."""

__version__ = '0.1.0'

"""Console scripts of collidability_ros."""

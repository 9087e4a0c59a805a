# Random moving-obstacle scenes on the paper's 4-link arm (issue 11), for collidability_sweep:
#   collidability_sweep config/sweeps/paper_arm.yaml --out out/sweep_paper --scenes 1000
# Ranges are [low, high], drawn uniformly; counts are whole numbers, both ends included.
sweep:
  name: paper_arm
  base:                          # relative to this file; gains, bounds and rates come from here
    kinematic: ../paper_kinematic.yaml
    dynamic: ../paper_dynamic.yaml
  laws: [kinematic, dynamic]
  measures: [collidability, conventional, none, collidability_smooth]
  # Multiples of the base file's alpha_measure, log-spaced, for collision rate against effort
  # at matched avoidance ('none' runs once). [1.0] runs the base gain only.
  alpha_factors: [1.0]
  transition_band_rad: 0.1       # band of the smooth cone-spline transition [rad]
  tail_s: 0.5                    # simulated time after the path ends [s]
  start:
    manipulability_min: 0.5      # H = sqrt(det(J J^T)) at the start and along the path [m^3]
    clearance_min_m: 0.05        # link-sphere clearance at t = 0 [m]
    joint_margin_rad: 0.1        # start this far inside the joint limits [rad]
    self_clearance_min_m: 0.0    # non-adjacent link capsules must not overlap [m]
    max_draws: 500
  path:
    direction: horizontal        # as the paper's path; 'sphere' for any direction
    length_m: [1.0, 2.8]
    duration_s: [1.5, 3.0]
  obstacles:
    count: [1, 2]
    radius_m: [0.15, 0.3]
    speed_m_s: [0.2, 1.0]
    direction: horizontal
    aim_time_fraction: [0.2, 0.9]
    miss_distance_m: [0.0, 0.6]  # centre offset from the aimed axis point [m]

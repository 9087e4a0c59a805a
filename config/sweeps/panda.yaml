# Random moving-obstacle scenes on the Franka Emika Panda (issue 11), for collidability_sweep:
#   collidability_sweep config/sweeps/panda.yaml --out out/sweep_panda --scenes 1000
# Ranges are [low, high], drawn uniformly; counts are whole numbers, both ends included.
sweep:
  name: panda
  base:                          # relative to this file; gains, limits, plane, self-collision
    kinematic: ../panda_kinematic.yaml
    dynamic: ../panda_dynamic.yaml
  laws: [kinematic, dynamic]
  measures: [collidability, conventional, none, collidability_smooth]
  alpha_factors: [1.0]           # multiples of the base alpha_measure (log-spaced for curves)
  transition_band_rad: 0.1
  tail_s: 0.5
  start:
    manipulability_min: 0.04     # H = sqrt(det(J J^T)) [m^3]; median over the joint box ~0.08
    clearance_min_m: 0.03
    joint_margin_rad: 0.1
    self_clearance_min_m: 0.0    # the base file's SRDF pairs
    max_draws: 1000
  path:
    direction: sphere
    length_m: [0.1, 0.35]
    duration_s: [2.0, 4.0]
  obstacles:
    count: [1, 2]
    radius_m: [0.05, 0.12]
    speed_m_s: [0.1, 0.4]
    direction: sphere
    aim_time_fraction: [0.2, 0.9]
    miss_distance_m: [0.0, 0.15]

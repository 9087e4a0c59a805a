# Random moving-obstacle scenes on the paper's 4-link arm (issue 11), for collidability_sweep:
#   collidability_sweep config/sweeps/paper_arm.yaml --out out/sweep_paper --scenes 1000
# Ranges are [low, high], drawn uniformly; counts are whole numbers, both ends included.
# Scale: four 1 m links (reach 4 m, link radius 0.1 m). The paper's scene: 2.83 m path in 2 s
# (kinematic) or 2.83 s rest to rest (dynamic), spheres of radius 0.25 m at 0.1 and 0.6 m/s; its
# task-only motion needs 45 % of the 3 rad/s speed bound and 75 % of the 300 N m torque bound.
# Tuned so that (docs/evaluation.md): 'none' follows the path (sub-mm tracking, no task
# scaling), about 60 % of the scenes collide without avoidance, and the bounds leave room for
# the null space (speed <= 50 %, torque <= 60 % for the task alone).
sweep:
  name: paper_arm
  base:                          # relative to this file; gains, bounds and rates come from here
    kinematic: ../paper_kinematic.yaml
    dynamic: ../paper_dynamic.yaml
  laws: [kinematic, dynamic]
  # Labels (docs/evaluation.md): *_safe with the safety filter (the base file's safety.*, else
  # its defaults), the others without it whatever the base file says; collidability_smooth
  # on the paper arm only (issue 18).
  measures: [none, collidability, conventional, collidability_safe, conventional_safe, none_safe,
             collidability_smooth]
  # Multiples of the base file's alpha_measure, log-spaced, for collision rate against effort
  # at matched avoidance ('none' runs once). [1.0] runs the base gain only.
  alpha_factors: [1.0]
  transition_band_rad: 0.1       # band of the smooth cone-spline transition [rad]
  tail_s: 0.5                    # simulated time after the path ends [s]
  start:
    manipulability_min: 0.5      # H = sqrt(det(J J^T)) at the start and along the path [m^3]
    # Spheres start at least this far from every link: with slow spheres aimed at t_aim, a
    # smaller value puts them next to a link at t = 0, leaving no time to avoid.
    clearance_min_m: 0.3         # link-sphere clearance at t = 0 [m]
    # Start and task-only path this far inside the +-pi limits: with 0.1, avoidance pushed
    # joint 1 into its limit and the task was lost.
    joint_margin_rad: 0.4
    self_clearance_min_m: 0.0    # non-adjacent link capsules must not overlap [m]
    task_speed_max_fraction: 0.5   # task-only max |qdot_i| / 3 rad/s along the path
    task_torque_max_fraction: 0.6  # task-only rest-to-rest max |tau_i| / 300 N m
    max_draws: 500
  path:
    direction: horizontal        # as the paper's path; 'sphere' for any direction
    length_m: [1.0, 2.5]         # 0.25-0.6 of the reach (paper: 2.83 m)
    duration_s: [2.0, 3.5]
  obstacles:
    count: [1, 2]
    radius_m: [0.1, 0.25]        # paper: 0.25
    speed_m_s: [0.2, 0.8]        # paper: 0.1 and 0.6
    direction: horizontal
    aim_time_fraction: [0.4, 0.9]
    # A sphere touches the aimed link's ellipsoid (radius 0.1) if miss < radius + 0.1.
    miss_distance_m: [0.0, 0.8]  # centre offset from the aimed axis point [m]

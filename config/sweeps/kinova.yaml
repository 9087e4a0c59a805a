# Random moving-obstacle scenes on the Kinova Jaco (j2s6s200) (issue 11), for collidability_sweep:
#   collidability_sweep config/sweeps/kinova.yaml --out out/sweep_kinova --scenes 1000
# Ranges are [low, high], drawn uniformly; counts are whole numbers, both ends included.
# Scale: reach about 0.9 m, thinner links than the Panda's (ellipsoid radius 0.04-0.06 m),
# hence a narrower miss range for the same share of collisions without avoidance (~55 %).
sweep:
  name: kinova
  base:                          # relative to this file; gains, limits, plane, self-collision
    kinematic: ../kinova_kinematic.yaml
    dynamic: ../kinova_dynamic.yaml
  laws: [kinematic, dynamic]
  # Labels (docs/evaluation.md): *_safe with the safety filter (the base file's safety.*, else
  # its defaults), the others without it whatever the base file says.
  measures: [none, collidability, conventional, collidability_safe, conventional_safe, none_safe]
  alpha_factors: [1.0]           # multiples of the base alpha_measure (log-spaced for curves)
  transition_band_rad: 0.1
  tail_s: 0.5
  start:
    manipulability_min: 0.04     # H = sqrt(det(J J^T)) [m^3]; median over the joint box ~0.07
    clearance_min_m: 0.1         # spheres start clear of every link (time to react)
    joint_margin_rad: 0.2        # start and task-only path this far inside the limits
    self_clearance_min_m: 0.0    # the base file's SRDF pairs
    geometry_self_clearance_min_m: 0.0  # and on the real geometry (what the metrics judge)
    task_speed_max_fraction: 0.5   # task-only max |qdot_i| / URDF speed bound along the path
    task_torque_max_fraction: 0.6  # task-only rest-to-rest max |tau_i| / URDF effort
    max_draws: 1000
  path:
    direction: sphere
    length_m: [0.15, 0.4]
    duration_s: [2.0, 4.0]
  obstacles:
    count: [1, 2]
    radius_m: [0.04, 0.1]
    speed_m_s: [0.1, 0.3]
    direction: sphere
    aim_time_fraction: [0.4, 0.9]
    miss_distance_m: [0.0, 0.25]
    # Links the null space can move away: not link 1 (on joint 1's axis) nor the fingers (they
    # carry the task point); spheres may still hit those on the way.
    aim_links: [j2s6s200_link_2, j2s6s200_link_3, j2s6s200_link_4, j2s6s200_link_5,
                j2s6s200_link_6]

# Random moving-obstacle scenes on the Universal Robots UR5 (issue 11), for collidability_sweep:
#   collidability_sweep config/sweeps/ur5.yaml --out out/sweep_ur5 --scenes 1000
# Ranges are [low, high], drawn uniformly; counts are whole numbers, both ends included.
# Scale: reach 0.85 m, link ellipsoids of 0.06-0.1 m radius; tuned as panda.yaml.
sweep:
  name: ur5
  base:                          # relative to this file; gains, limits, plane, self-collision
    kinematic: ../ur5_kinematic.yaml
    dynamic: ../ur5_dynamic.yaml
  laws: [kinematic, dynamic]
  # Labels (docs/evaluation.md): *_safe with the safety filter (the base file's safety.*, else
  # its defaults), the others without it whatever the base file says.
  measures: [none, collidability, conventional, collidability_safe, conventional_safe, none_safe]
  alpha_factors: [1.0]           # multiples of the base alpha_measure (log-spaced for curves)
  transition_band_rad: 0.1
  tail_s: 0.5
  start:
    manipulability_min: 0.03     # H = sqrt(det(J J^T)) [m^3]; median over the joint box ~0.04
    clearance_min_m: 0.1         # spheres start clear of every link (time to react)
    joint_margin_rad: 0.2        # start and task-only path this far inside the limits
    # The base start already has SRDF-enabled wrist ellipsoids overlapping (up to 5 cm, a fit
    # artefact), so a start check would reject every draw: off.
    self_clearance_min_m: null
    # On the real geometry instead (the hulls and SRDF pairs the run's metrics judge): no start
    # already in self-collision (without it 8 of the first 188 scenes were).
    geometry_self_clearance_min_m: 0.0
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
    miss_distance_m: [0.0, 0.4]
    # Links the null space can move away: not the shoulder (on joint 1's axis) nor wrist 3 and
    # the tool (they carry the task point); spheres may still hit those on the way.
    aim_links: [upper_arm_link, forearm_link, wrist_1_link, wrist_2_link]

# Random moving-obstacle scenes on the Franka Emika Panda (issue 11), for collidability_sweep:
#   collidability_sweep config/sweeps/panda.yaml --out out/sweep_panda --scenes 1000
# Ranges are [low, high], drawn uniformly; counts are whole numbers, both ends included.
# Scale: reach 0.855 m, link ellipsoids of 0.05-0.09 m radius. Tuned (docs/evaluation.md) so
# that 'none' follows the path (sub-mm, no task scaling), about 60 % of the scenes collide
# without avoidance and the task alone leaves half the speed and 40 % of the torque bound to
# the null space.
sweep:
  name: panda
  base:                          # relative to this file; gains, limits, plane, self-collision
    kinematic: ../panda_kinematic.yaml
    dynamic: ../panda_dynamic.yaml
  laws: [kinematic, dynamic]
  # Labels (docs/evaluation.md): *_safe with the safety filter (the base file's safety.*, else
  # its defaults), the others without it whatever the base file says; neo: NEO on the same
  # scenes (kinematic law; skipped with one line outside .venv-bench).
  measures: [none, collidability, conventional, collidability_safe, conventional_safe, none_safe,
             neo]
  alpha_factors: [1.0]           # multiples of the base alpha_measure (log-spaced for curves)
  transition_band_rad: 0.1
  tail_s: 0.5
  start:
    manipulability_min: 0.04     # H = sqrt(det(J J^T)) [m^3]; median over the joint box ~0.08
    clearance_min_m: 0.1         # spheres start clear of every link (time to react)
    joint_margin_rad: 0.2        # start and task-only path this far inside the limits
    self_clearance_min_m: 0.0    # the base file's SRDF pairs
    task_speed_max_fraction: 0.5   # task-only max |qdot_i| / URDF speed bound along the path
    task_torque_max_fraction: 0.6  # task-only rest-to-rest max |tau_i| / 87 or 12 N m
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
    # Links the null space can move away: not panda_link1/2 (on joint 1's axis) nor the hand
    # and fingers (they carry the task point); spheres may still hit those on the way.
    aim_links: [panda_link3, panda_link4, panda_link5, panda_link6, panda_link7]

# Franka Emika Panda (example-robot-data), kinematic law: 7 arm joints, the fingers locked closed
# (preset of the named robot), gravity on, the URDF's own position, velocity and effort limits.
# Scene: the hand moves sideways at constant speed while a sphere crosses the arm at elbow
# height; left alone (measure 'none') the sphere hits links 3-4, the null space (elbow swivel)
# has room to let it pass. Checked by test/closed_loop (an independent coal check on the meshes).
obstacle_tracker:
  ros__parameters:
    source: scripted
    publish_rate_hz: 100.0
    frame_id: world
    obstacles:
      names: [crossing]
      crossing:
        # Comes in from the robot's left (+y) at the height of the elbow, behind the shoulder
        # line (-x), and passes through where links 3-4 are at the start.
        position_m: [-0.2, 0.6, 0.65]
        velocity_m_s: [0.0, -0.3, 0.0]
        radius_m: 0.1

redundancy_controller:
  ros__parameters:
    robot:
      urdf: panda                   # example-robot-data's panda.urdf, SRDF, panda_hand_tcp
      gravity_m_s2: [0.0, 0.0, -9.81]
      ellipsoids:
        fit: collision              # tightest prolate ellipsoid around each link's meshes
    law: kinematic
    measure: collidability
    # The outer loop in front of a real arm's ros2_control velocity interface (README "Steering
    # it live": rates); the plant below integrates at its own rate_hz between states.
    control_rate_hz: 250.0
    # Obstacle gain: the Panda's links are ~0.3 m (the paper's 1.2 m), so a gentler push than
    # the paper's -0.4 already clears the sphere by several cm; the paper's gain moves the arm
    # half as much again and drives joint 2 onto its limit (the bounds hold it there).
    alpha_measure: -0.05
    alpha_manipulability: 0.0      # the task is far from singular; keep the comparison clean
    collidability:
      phi_max_rad: 1.2
      gradient: exact
    kinematic:
      position_gain_per_s: 20.0
      # velocity_limit_rad_s unset: the URDF's (2.175 rad/s joints 1-4, 2.61 rad/s joints 5-7).
    # Joint position limits from the URDF, as hard velocity bounds (joint_limits.* defaults).
    joint_limits:
      enabled: true
    saturation: sns                 # saturate offending joints first, scale the task last
    # Keep-out plane: the base plane z = 0 (the table the robot stands on).
    plane:
      enabled: true
      normal: [0.0, 0.0, 1.0]
      offset_m: 0.0
    alpha_plane: -0.05
    # Self-collision between the SRDF's enabled pairs.
    self_collision:
      enabled: true
    alpha_self_collision: -0.01
    # Safety filter after the law (core/laws/safety.py): a hard barrier on the distance of the
    # URDF's collision geometry to every sphere and to the plane; the measure keeps the
    # motion small, the filter keeps the robot clear where the null space cannot.
    safety:
      enabled: true
      self_collision: true          # rows for the SRDF's pairs (docs/safety.md)
      joint_limits: true            # rows for the URDF's position limits
    trajectory:
      kind: constant_velocity
      vector: [0.0, 0.1, 0.0]       # [m/s] sideways, towards the sphere
      duration_s: 3.0
      start_at_current: true
    timing:
      mode: lockstep

simulated_plant:
  ros__parameters:
    robot:
      urdf: panda
      gravity_m_s2: [0.0, 0.0, -9.81]
      ellipsoids:
        fit: collision
    mode: velocity
    rate_hz: 1000.0
    joint_state_rate_hz: 250.0     # one state per control tick
    # Franka's "ready" pose: elbow up and behind the shoulder line, hand pointing down.
    initial_position_rad: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    # velocity_limit_rad_s and torque_limit_nm unset: the URDF's.
    duration_s: 3.0
    timing:
      mode: lockstep

# Universal Robots UR5 (example-robot-data ur5_robot.urdf), kinematic law: 6 joints, a position
# task (3 of 6 DoF), so a 3-D null space; gravity on, the URDF's own limits.
# Scene: the tool moves sideways while a sphere crosses just above the forearm and wrist;
# left alone (measure 'none') it hits the forearm, the null space (tilting the wrist about the
# tool point, which drags the elbow along) lets it pass. Checked by test/closed_loop.
obstacle_tracker:
  ros__parameters:
    source: scripted
    publish_rate_hz: 100.0
    frame_id: world
    obstacles:
      names: [crossing]
      crossing:
        # Comes in from +y a few cm above the horizontal forearm, over the wrist, and passes
        # through where the forearm and wrist 1 are at the start.
        position_m: [0.39, 0.6, 0.57]
        velocity_m_s: [0.0, -0.3, 0.0]
        radius_m: 0.08

redundancy_controller:
  ros__parameters:
    robot:
      urdf: ur5                     # example-robot-data's ur5_robot.urdf, ur5.srdf, tool0
      gravity_m_s2: [0.0, 0.0, -9.81]
      ellipsoids:
        fit: collision              # tightest prolate ellipsoid around each link's meshes
    law: kinematic
    measure: collidability
    # The outer loop in front of a real arm's ros2_control velocity interface (README "Steering
    # it live": rates); the plant below integrates at its own rate_hz between states.
    control_rate_hz: 250.0
    # Obstacle gain: links of ~0.4 m (the paper's 1.2 m), so a gentler push than the paper's
    # -0.4 already clears the sphere by several cm.
    alpha_measure: -0.05
    alpha_manipulability: 0.0      # the task is far from singular; keep the comparison clean
    collidability:
      phi_max_rad: 1.2
      gradient: exact
    kinematic:
      position_gain_per_s: 20.0
      # velocity_limit_rad_s unset: the URDF's (3.15 rad/s joints 1-3, 3.2 rad/s wrist).
    # Joint position limits from the URDF, as hard velocity bounds (joint_limits.* defaults).
    joint_limits:
      enabled: true
    saturation: sns                 # saturate offending joints first, scale the task last
    # Keep-out plane. The term acts on the link ellipsoids, and the upper arm's (it encloses
    # the shoulder housing, which pivots 9 cm above the mounting surface) reaches 7-8 cm below
    # z = 0 whenever the upper arm is upright: a plane at z = 0 would push it for ever, even
    # with measure 'none'. The plane sits 10 cm below the mounting surface with a short
    # influence distance; test/closed_loop still checks every moving mesh against z = 0.
    plane:
      enabled: true
      normal: [0.0, 0.0, 1.0]
      offset_m: -0.1
      influence_distance_m: 0.02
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
      urdf: ur5
      gravity_m_s2: [0.0, 0.0, -9.81]
      ellipsoids:
        fit: collision
    mode: velocity
    rate_hz: 1000.0
    joint_state_rate_hz: 250.0     # one state per control tick
    # Upper arm vertical, forearm horizontal towards +x, tool pointing down.
    initial_position_rad: [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]
    # velocity_limit_rad_s and torque_limit_nm unset: the URDF's.
    duration_s: 3.0
    timing:
      mode: lockstep

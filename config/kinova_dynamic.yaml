# Kinova Jaco 2 j2s6s200 (example-robot-data kinova.urdf), dynamic (torque) law: 6 joints (1,
# 4 and 6 continuous, given as angles), a position task, so a 3-D null space; gravity on, the
# URDF's own limits (its joints are slow: 0.63-0.84 rad/s).
# Scene: the hand moves slowly sideways while a sphere crosses just above the forearm and
# wrist; left alone (measure 'none') it hits links 4-5, the null space lets it pass. Checked
# by test/closed_loop.
obstacle_tracker:
  ros__parameters:
    source: scripted
    publish_rate_hz: 100.0
    frame_id: world
    obstacles:
      names: [crossing]
      crossing:
        # Comes in from +y a few cm above the forearm, over the wrist, and passes through where
        # links 4-5 are at the start.
        position_m: [0.33, 0.5, 0.70]
        velocity_m_s: [0.0, -0.2, 0.0]
        radius_m: 0.07

redundancy_controller:
  ros__parameters:
    robot:
      urdf: kinova                  # example-robot-data's kinova.urdf, j2s6s200_end_effector
      # example-robot-data's kinova.srdf disables no pair, so links touching by construction
      # (adjacent ones, the fingers on the hand) would collide for ever: kinova.srdf next to
      # this file disables them, as MoveIt's setup assistant does.
      srdf: kinova.srdf
      gravity_m_s2: [0.0, 0.0, -9.81]
      ellipsoids:
        fit: collision              # tightest prolate ellipsoid around each link's meshes
    law: dynamic
    measure: collidability
    control_rate_hz: 1000.0
    # Obstacle gain: links of ~0.4 m (the paper's 1.2 m), so a gentler push than the paper's
    # -0.4 already clears the sphere by several cm.
    alpha_measure: -0.05
    alpha_manipulability: 0.0      # the task is far from singular; keep the comparison clean
    collidability:
      phi_max_rad: 1.2
      gradient: exact
    dynamic:
      # Task gains for a critically damped error (K_v^2 = 4 K_p) at 20 rad/s bandwidth.
      position_gain_per_s2: 400.0
      velocity_gain_per_s: 40.0
      nullspace_gain_per_s: 20.0
      # torque_limit_nm unset: the URDF's (40, 80, 40 N m joints 1-3, 20 N m wrist).
    # Joint position and velocity limits from the URDF, as hard acceleration bounds: the joint
    # can always stop before its limit with the torque it has (joint_limits.* defaults).
    joint_limits:
      enabled: true
    saturation: sns                 # saturate offending joints first, scale the task last
    # Keep-out plane: the base plane z = 0 (the mounting surface).
    plane:
      enabled: true
      normal: [0.0, 0.0, 1.0]
      offset_m: 0.0
    alpha_plane: -0.05
    # Self-collision between the SRDF's enabled pairs (robot.srdf).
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
      vector: [0.0, 0.05, 0.0]      # [m/s] sideways, towards the sphere
      duration_s: 3.0
      start_at_current: true
    timing:
      mode: lockstep

simulated_plant:
  ros__parameters:
    robot:
      urdf: kinova
      srdf: kinova.srdf
      gravity_m_s2: [0.0, 0.0, -9.81]
      ellipsoids:
        fit: collision
    mode: torque
    rate_hz: 1000.0
    joint_state_rate_hz: 1000.0
    # Upper arm near vertical, forearm forward (+x), hand down; one angle per joint.
    initial_position_rad: [1.57, 3.0, 4.7, 0.0, 2.4, 0.0]
    # velocity_limit_rad_s and torque_limit_nm unset: the URDF's.
    duration_s: 3.0
    timing:
      mode: lockstep

# Section 4 of Choi and Kim, dynamic case: torque-bounded dynamic law.
# One file configures the three nodes and `collidability_sim`. Values the paper gives are
# marked (paper); every other value is a documented choice (see README, "Paper scenario").
obstacle_tracker:
  ros__parameters:
    source: scripted
    publish_rate_hz: 100.0
    frame_id: world
    obstacles:
      # Two spheres in uniform motion (paper: "two spherical obstacles do uniform motion").
      names: [oncoming, receding]
      oncoming:
        # Crosses the path of links 3 and 4 as they sweep towards +x, +y: links approach it.
        position_m: [2.6, -0.5, 0.2]
        velocity_m_s: [-0.6, 0.0, 0.0]
        radius_m: 0.25
      receding:
        # Starts just behind link 2, which moves away from it: only distance reacts to it.
        position_m: [0.1, -1.9, 0.2]
        velocity_m_s: [0.0, -0.1, 0.0]
        radius_m: 0.25

redundancy_controller:
  ros__parameters:
    robot:
      urdf: paper_arm
      ee_frame: ee
      gravity_m_s2: [0.0, 0.0, 0.0]
      ellipsoids:
        fit: explicit
        names: [link1, link2, link3, link4]
        link1: {frame: link1, center_m: [0.5, 0.0, 0.0], axis: [1.0, 0.0, 0.0], semi_axes_m: [0.6, 0.1]}
        link2: {frame: link2, center_m: [0.5, 0.0, 0.0], axis: [1.0, 0.0, 0.0], semi_axes_m: [0.6, 0.1]}
        link3: {frame: link3, center_m: [0.5, 0.0, 0.0], axis: [1.0, 0.0, 0.0], semi_axes_m: [0.6, 0.1]}
        link4: {frame: link4, center_m: [0.5, 0.0, 0.0], axis: [1.0, 0.0, 0.0], semi_axes_m: [0.6, 0.1]}
    law: dynamic
    measure: collidability
    control_rate_hz: 1000.0
    alpha_measure: -0.292        # (paper)
    alpha_manipulability: 0.1    # (paper)
    collidability:
      phi_max_rad: 1.2
      gradient: exact
    dynamic:
      position_gain_per_s2: 400.0
      velocity_gain_per_s: 40.0
      nullspace_gain_per_s: 20.0
      torque_limit_nm: [300.0]      # (paper)
    joint_limits:
      # The paper's law bounds the torque only. With the limits on, the law also keeps
      # |qdot| <= 3 rad/s itself (acceleration bounds); only the conventional run reaches that
      # speed, and its numbers then change (tracking 3.7 mm, torque 180.7 N m s, task scaled).
      enabled: false
    trajectory:
      kind: bang_bang
      vector: [-1.0, 1.0, 0.0]      # (paper) first-half acceleration [m/s^2]
      # Rest to rest over the kinematic case's path length, 2 sqrt(2) m: T = 2 sqrt(2) s.
      duration_s: 2.8284271247

      start_at_current: true
    timing:
      mode: lockstep

simulated_plant:
  ros__parameters:
    robot:
      urdf: paper_arm
      ee_frame: ee
      gravity_m_s2: [0.0, 0.0, 0.0]
      ellipsoids:
        fit: explicit
        names: [link1, link2, link3, link4]
        link1: {frame: link1, center_m: [0.5, 0.0, 0.0], axis: [1.0, 0.0, 0.0], semi_axes_m: [0.6, 0.1]}
        link2: {frame: link2, center_m: [0.5, 0.0, 0.0], axis: [1.0, 0.0, 0.0], semi_axes_m: [0.6, 0.1]}
        link3: {frame: link3, center_m: [0.5, 0.0, 0.0], axis: [1.0, 0.0, 0.0], semi_axes_m: [0.6, 0.1]}
        link4: {frame: link4, center_m: [0.5, 0.0, 0.0], axis: [1.0, 0.0, 0.0], semi_axes_m: [0.6, 0.1]}
    mode: torque
    rate_hz: 1000.0
    joint_state_rate_hz: 1000.0
    # End effector at (2.0, -0.5, 0.3) m, links zig-zagging near the horizontal plane.
    initial_position_rad: [-1.2773, -0.3215, 2.0190, -0.2698]
    velocity_limit_rad_s: [3.0]
    torque_limit_nm: [300.0]
    duration_s: 3.5
    timing:
      mode: lockstep

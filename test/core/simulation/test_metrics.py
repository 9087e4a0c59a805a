"""Metrics of constructed runs whose answers are known by construction."""

import math

import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.model.geometry import RobotGeometry, clearance_series
from collidability_ros.core.simulation.metrics import compute_metrics
from collidability_ros.core.simulation.run_result import RunInfo, RunResult

T, n, L, N = 6, 2, 1, 2

BOX = """<?xml version="1.0"?>
<robot name="box">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/>
  </joint>
  <link name="l1">
    <collision><geometry><box size="0.2 0.2 0.2"/></geometry></collision>
  </link>
</robot>
"""


def run(law='kinematic', **overrides):
    """A run of T ticks with every array zero unless overridden."""
    info = RunInfo(
        name='constructed',
        law=law,
        measure='collidability',
        joint_names=('j1', 'j2'),
        link_names=('l1',),
        obstacle_names=('a', 'b'),
        velocity_limit_rad_s=(1.0, 1.0),
        torque_limit_nm=(10.0, 10.0) if law == 'dynamic' else (),
        control_period_s=0.1,
        plant_velocity_limit_rad_s=(1.0, 2.0),
        plant_torque_limit_nm=(5.0, 5.0) if law == 'dynamic' else (),
    )
    arrays = dict(
        t_s=0.1 * np.arange(T),
        q=np.zeros((T, n)),
        qdot=np.zeros((T, n)),
        tau=np.zeros((T, n)),
        command=np.zeros((T, n)),
        qdot_N=np.zeros((T, n)),
        x_d=np.zeros((T, 3)),
        x_e=np.zeros((T, 3)),
        obstacle_p_W=np.zeros((T, N, 3)),
        obstacle_v_W=np.zeros((T, N, 3)),
        obstacle_radius_m=np.full(N, 0.1),
        measure_value=np.zeros(T),
        manipulability=np.ones(T),
        pair_region=np.zeros((T, L, N)),
        pair_distance_m=np.ones((T, L, N)),
        clearance_m=np.ones((T, L, N)),
        task_scale=np.ones(T),
        null_scale=np.ones(T),
        damping=np.zeros(T),
        infeasible=np.zeros(T, dtype=bool),
        chain_W=np.zeros((T, 3, 3)),
        p_WC=np.zeros((T, L, 3)),
        R_WE=np.tile(np.eye(3), (T, L, 1, 1)),
        semi_axes_m=np.array([[0.5, 0.1]]),
    )
    arrays.update(overrides)
    return RunResult(info=info, **arrays)


def test_robot_clearance_of_a_sphere_at_a_known_distance_from_a_box_link():
    model = pin.buildModelFromXML(BOX)
    geom = pin.buildGeomFromUrdfString(model, BOX, pin.GeometryType.COLLISION)
    geometry = RobotGeometry.from_models(model, geom)
    # Sphere a (r = 0.1 m) comes in along x to 0.25 m from the box centre, then leaves: the
    # box face is at 0.1 m, so the clearance bottoms out at 0.25 - 0.1 - 0.1 = 0.05 m at tick 3.
    # Sphere b sits still 0.5 m above the box: 0.5 - 0.1 - 0.1 = 0.3 m throughout.
    x = np.array([1.0, 0.7, 0.4, 0.25, 0.5, 0.9])
    p = np.zeros((T, N, 3))
    p[:, 0, 0], p[:, 1, 2] = x, 0.5
    q = np.zeros((T, 1))
    series = clearance_series(geometry, q, p, np.full(N, 0.1), t_s=0.1 * np.arange(T))
    # Ellipsoid clearances that disagree (a penetration the meshes do not see).
    ellipsoid = np.ones((T, L, N))
    ellipsoid[3, 0, 0] = -0.01
    metrics = compute_metrics(
        run(obstacle_p_W=p, robot_clearance_m=series.obstacle_m, clearance_m=ellipsoid)
    )
    assert metrics.min_clearance_m == pytest.approx(0.05, abs=1e-9)
    assert not metrics.collided
    assert metrics.min_ellipsoid_clearance_m == pytest.approx(-0.01)
    after = dict(metrics.min_clearance_after_start_m)
    assert after['a'] == pytest.approx(0.05, abs=1e-9) and after['b'] == pytest.approx(0.3)
    flat = metrics.as_dict()
    assert flat['min_clearance_after_start_m.a'] == pytest.approx(0.05, abs=1e-9)


def test_clearance_after_the_start_leaves_out_tick_zero():
    robot = np.full((T, N), 0.4)
    robot[0, 0] = 0.01  # only at t = 0
    metrics = compute_metrics(run(robot_clearance_m=robot))
    assert metrics.min_clearance_m == pytest.approx(0.01)
    assert dict(metrics.min_clearance_after_start_m)['a'] == pytest.approx(0.4)


def test_without_robot_geometry_the_ellipsoid_clearance_is_reported():
    ellipsoid = np.full((T, L, N), 0.2)
    ellipsoid[2, 0, 1] = -0.02
    metrics = compute_metrics(run(clearance_m=ellipsoid))
    assert metrics.min_clearance_m == pytest.approx(-0.02) and metrics.collided
    assert math.isnan(metrics.min_self_clearance_m) and not metrics.self_collided
    assert math.isnan(metrics.min_plane_clearance_m)
    assert math.isnan(metrics.max_joint_limit_excess_rad)


def test_unresolved_ellipsoid_pairs_are_left_out():
    """A minimum-only run leaves the pairs that cannot hold the minimum NaN."""
    ellipsoid = np.full((T, L, N), np.nan)
    ellipsoid[3, 0, 0], ellipsoid[4, 0, 1] = 0.07, 0.05
    metrics = compute_metrics(run(clearance_m=ellipsoid))
    assert metrics.min_ellipsoid_clearance_m == pytest.approx(0.05)
    assert metrics.min_clearance_m == pytest.approx(0.05) and not metrics.collided


def test_nan_ticks_are_not_evaluated_ticks():
    robot = np.full((T, N), np.nan)
    robot[::2] = 0.3
    self_m = np.full(T, np.nan)
    self_m[1] = -0.001
    metrics = compute_metrics(run(robot_clearance_m=robot, self_clearance_m=self_m))
    assert metrics.min_clearance_m == pytest.approx(0.3)
    assert metrics.min_self_clearance_m == pytest.approx(-0.001) and metrics.self_collided


def test_plane_and_joint_limit_metrics_are_the_series_extremes():
    plane = np.array([0.3, 0.2, 0.05, 0.1, 0.2, 0.3])
    excess = np.array([0.0, 0.0, 0.02, 0.0, 0.0, 0.0])
    metrics = compute_metrics(run(plane_clearance_m=plane, joint_limit_excess_rad=excess))
    assert metrics.min_plane_clearance_m == pytest.approx(0.05)
    assert metrics.max_joint_limit_excess_rad == pytest.approx(0.02)


def test_plant_clamps_are_counted_per_tick():
    # Kinematic: the plant clamps joint 1 beyond 1 rad/s and joint 2 beyond 2 rad/s.
    command = np.zeros((T, n))
    command[1] = [1.5, 0.0]  # clamped (joint 1)
    command[2] = [0.0, 1.5]  # not clamped: joint 2 allows 2 rad/s
    command[4] = [-1.2, -2.5]  # clamped (both, counted once)
    assert compute_metrics(run(command=command)).plant_clamp_steps == 2
    # Dynamic: torque beyond 5 N m, or a velocity sitting on the plant's bound.
    tau = np.zeros((T, n))
    tau[0] = [6.0, 0.0]
    qdot = np.zeros((T, n))
    qdot[3] = [0.0, 2.0]
    qdot[5] = [0.99, 0.0]
    metrics = compute_metrics(run('dynamic', command=tau, qdot=qdot))
    assert metrics.plant_clamp_steps == 2

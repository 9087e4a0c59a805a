"""Keep-out plane: support distance against coal, barrier shape, finite-difference gradient."""

import coal
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.exceptions import ConfigError
from collidability_ros.core.measures.plane import (
    PlaneParams,
    ellipsoid_plane_distance,
    inverse_distance_barrier,
    plane_term,
)
from collidability_ros.core.model.robot import RobotModel, paper_arm_urdf_path

ROBOT = RobotModel.from_urdf(paper_arm_urdf_path(), 'ee', None)


def kinematics(q):
    return ROBOT.ellipsoid_kinematics(ROBOT.create_data(), q)


def unit(v):
    return np.asarray(v) / np.linalg.norm(v)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_support_distance_matches_coal_halfspace_distance(seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, ROBOT.nq)
    n = unit(rng.normal(size=3))
    kin = kinematics(q)
    # Offset well below every ellipsoid so that all distances are positive.
    offset = float(np.min(kin.p_WC @ n) - 1.5 - rng.uniform(0.0, 0.5))
    h, _ = ellipsoid_plane_distance(kin, n, offset)
    # coal's half-space {x : n.x <= d} is the forbidden side.
    halfspace = coal.Halfspace(n, offset)
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    for i in range(len(kin.a)):
        ellipsoid = coal.Ellipsoid(kin.a[i], kin.b[i], kin.b[i])
        result.clear()
        d = coal.distance(
            ellipsoid,
            coal.Transform3s(kin.R_WE[i], kin.p_WC[i]),
            halfspace,
            coal.Transform3s(),
            request,
            result,
        )
        assert h[i] == pytest.approx(d, abs=1e-6)


@pytest.mark.parametrize('seed', range(12))
def test_gradient_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, ROBOT.nq)
    n = unit(rng.normal(size=3))
    kin = kinematics(q)
    # Plane within the influence zone of some links, none in contact.
    lowest, _ = ellipsoid_plane_distance(kin, n, 0.0)
    params = PlaneParams(tuple(n), float(np.min(lowest) - 0.05), 1e-3, 0.3)
    result = plane_term(kin, params)
    assert np.any(result.distance_m < 0.3) and np.all(result.distance_m > 0.0)
    step = 1e-6
    fd = np.zeros(ROBOT.nv)
    for k in range(ROBOT.nv):
        dq = np.zeros(ROBOT.nv)
        dq[k] = step
        plus = plane_term(kinematics(pin.integrate(ROBOT.model, q, dq)), params).value
        minus = plane_term(kinematics(pin.integrate(ROBOT.model, q, -dq)), params).value
        fd[k] = (plus - minus) / (2 * step)
    assert np.allclose(result.gradient, fd, rtol=1e-4, atol=1e-4 * max(1.0, np.abs(fd).max()))


def test_descending_the_term_lifts_the_lowest_link():
    q = np.array([0.3, 0.4, -0.5, 0.2])
    params = PlaneParams((0.0, 0.0, 1.0), -0.2, 1e-3, 0.5)
    kin = kinematics(q)
    before = plane_term(kin, params)
    q_next = pin.integrate(ROBOT.model, q, -1e-3 * before.gradient)
    after = plane_term(kinematics(q_next), params)
    assert after.value < before.value
    assert np.min(after.distance_m) > np.min(before.distance_m)


def test_barrier_is_zero_with_zero_slope_at_the_influence_distance_and_grows_inside():
    h = np.array([-0.01, 0.0, 0.01, 0.05, 0.0999999, 0.1, 0.5])
    c, dc = inverse_distance_barrier(h, 1e-3, 0.1)
    assert c[-1] == 0.0 and dc[-1] == 0.0 and c[-2] == 0.0
    assert c[4] == pytest.approx(0.0, abs=1e-9) and dc[4] == pytest.approx(0.0, abs=1e-3)
    assert np.all(np.diff(c[:5]) < 0.0)  # decreasing with distance, penetration included
    # Slope against central differences where the barrier is smooth.
    for x in (0.01, 0.05, -0.01):
        step = 1e-7
        up, _ = inverse_distance_barrier(np.array([x + step]), 1e-3, 0.1)
        down, _ = inverse_distance_barrier(np.array([x - step]), 1e-3, 0.1)
        _, slope = inverse_distance_barrier(np.array([x]), 1e-3, 0.1)
        assert slope[0] == pytest.approx((up[0] - down[0]) / (2 * step), rel=1e-5)


def test_params_are_validated_and_normalised():
    assert PlaneParams((0.0, 0.0, 2.0)).normal == (0.0, 0.0, 1.0)
    with pytest.raises(ConfigError, match='plane.normal'):
        PlaneParams((0.0, 0.0, 0.0))
    with pytest.raises(ConfigError, match='plane.influence_distance_m'):
        PlaneParams(influence_distance_m=0.0)


def test_closed_loop_the_plane_term_moves_the_links_away_and_keeps_the_task():
    """Paper arm holding its end effector under a ceiling 3 cm above its highest ellipsoid."""
    from pathlib import Path

    from collidability_ros.core.config.scenario import load_scenario
    from collidability_ros.core.simulation.metrics import compute_metrics
    from collidability_ros.core.simulation.simulator import simulate

    config = Path(__file__).resolve().parents[3] / 'config' / 'paper_kinematic.yaml'
    hold = {'measure': 'none', 'alpha_manipulability': 0.0, 'trajectory.vector': [0.0] * 3}
    paper = load_scenario(config)
    robot, q0 = paper.controller.robot, paper.plant.q0
    ceiling = np.array([0.0, 0.0, -1.0])  # free side below: n.x >= d is z <= -d

    # The controller's own (explicit) ellipsoids, not the joint fit of ROBOT.
    def kin(q):
        return robot.ellipsoid_kinematics(robot.create_data(), q)

    h0, _ = ellipsoid_plane_distance(kin(q0), ceiling, 0.0)
    offset = float(h0.min() - 0.03)

    def run(enabled):
        ctrl = dict(hold)
        ctrl.update({
            'plane.enabled': enabled, 'plane.normal': ceiling.tolist(), 'plane.offset_m': offset,
            'plane.influence_distance_m': 0.1, 'alpha_plane': -0.05,
        })  # fmt: skip
        scenario = load_scenario(
            config, {'redundancy_controller': ctrl, 'simulated_plant': {'duration_s': 1.0}}
        )
        return simulate(scenario)

    off, on = run(False), run(True)
    # Without the term nothing moves (the task holds still); with it the closest link
    # ellipsoid, 3 cm from the plane at the start, ends farther, with the task kept.
    last = [
        ellipsoid_plane_distance(kin(robot.configuration(r.q[-1])), ceiling, offset)[0]
        for r in (off, on)
    ]
    assert np.min(last[0]) == pytest.approx(0.03, abs=1e-9)
    assert np.min(last[1]) > 0.045
    assert compute_metrics(on).max_tracking_error_m < 1e-4
    # The robot's own geometry (cylinders) never reaches the plane and gets farther from it.
    plane = on.plane_clearance_m
    assert np.all(plane > 0.0) and plane[-1] > plane[0] + 0.01
    assert off.plane_clearance_m.size == 0  # no plane configured, no plane series


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_compiled_term_is_the_numpy_reference(seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, ROBOT.nq)
    n = unit(rng.normal(size=3))
    kin = kinematics(q)
    h_ref, dh_ref = ellipsoid_plane_distance(kin, n, 0.0)
    # Offsets that put links in penetration, in the influence zone and beyond it.
    params = PlaneParams(tuple(n), float(np.median(h_ref)), 1e-3, 0.4)
    result = plane_term(kin, params)
    h = h_ref - params.offset_m
    c, dc = inverse_distance_barrier(h, params.distance_floor_m, params.influence_distance_m)
    assert np.allclose(result.distance_m, h, atol=1e-12)
    assert result.value == pytest.approx(c.sum(), rel=1e-12, abs=1e-12)
    assert np.allclose(result.gradient, dc @ dh_ref, rtol=1e-10, atol=1e-9)

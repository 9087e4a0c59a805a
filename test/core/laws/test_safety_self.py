"""The safety filter's self-collision and joint-limit rows (core/laws/safety.py).

Checked against what they claim to be, computed here from scratch: each self row's distance is
coal's distance between the two objects' convex hulls (their placements from Pinocchio), its
``-A`` the central finite difference of that distance through ``pin.integrate``; the
joint-limit rows hold on the filter's output (both laws) whenever the filter reports it
feasible.
"""

from __future__ import annotations

from pathlib import Path

import coal
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.exceptions import ConfigError
from collidability_ros.core.laws.safety import (
    ROW_JOINT_LIMIT,
    ROW_SELF,
    SafetyConfig,
    SafetyFilter,
)
from collidability_ros.core.laws.task import compute_task_state
from collidability_ros.core.measures.plane import PlaneParams
from collidability_ros.core.model.obstacles import SphereObstacles

CONFIG = Path(__file__).resolve().parents[3] / 'config'
_SCENARIO = {}
# coal's GJK/EPA run to 1e-12 [m]: the default tolerance (1e-6) overestimates a distance by up
# to ~1e-7 m, too coarse for central differences of 1e-6 rad.
_REQUEST = coal.DistanceRequest()
_REQUEST.gjk_tolerance = 1e-12
_REQUEST.epa_tolerance = 1e-12


def _panda(law: str = 'kinematic'):
    if law not in _SCENARIO:
        _SCENARIO[law] = load_scenario(CONFIG / f'panda_{law}.yaml')
    return _SCENARIO[law]


def _state(robot, fraction: np.ndarray) -> np.ndarray:
    """A configuration from fractions of each joint's range (0 and 1: on the limits)."""
    lo, hi = robot.limits.lower_rad, robot.limits.upper_rad
    return robot.configuration(lo + fraction * (hi - lo))


def _kinematics(robot, q: np.ndarray) -> pin.Data:
    data = robot.create_data()
    pin.computeJointJacobians(robot.model, data, q)
    return data


def _pair_distance(filt: SafetyFilter, robot, q, a: int, b: int) -> float:
    """Signed distance of the hulls of objects a and b at q, computed here."""
    geometry = filt.geometry
    geom_data = geometry.geom_model.createData()
    data = robot.create_data()
    pin.updateGeometryPlacements(robot.model, data, geometry.geom_model, geom_data, q)
    Ma, Mb = geom_data.oMg[a], geom_data.oMg[b]
    return coal.distance(
        geometry.hull(a),
        coal.Transform3s(Ma.rotation, Ma.translation),
        geometry.hull(b),
        coal.Transform3s(Mb.rotation, Mb.translation),
        _REQUEST,
        coal.DistanceResult(),
    )


def _law_inputs(robot, q):
    task = compute_task_state(
        robot.model, robot.create_data(), q, np.zeros(robot.nv), robot.ee_frame_id, False
    )
    J = task.J
    return J, np.eye(robot.nv) - np.linalg.pinv(J) @ J


unit = st.floats(0.0, 1.0)
fractions = st.lists(unit, min_size=7, max_size=7).map(np.array)
# Near either end of each range: the joint-limit rows' side of the configuration space.
near_ends = st.lists(
    st.one_of(st.floats(-0.02, 0.05), st.floats(0.95, 1.02)), min_size=7, max_size=7
).map(np.array)


def test_config_errors_name_the_parameter():
    with pytest.raises(ConfigError, match='safety.self_margin_m'):
        SafetyConfig(self_influence_distance_m=0.01)  # below self_margin_m
    with pytest.raises(ConfigError, match='safety.self_influence_distance_m'):
        SafetyConfig(self_influence_distance_m=2.0)
    with pytest.raises(ConfigError, match='safety.joint_limit_margin_rad'):
        SafetyConfig(joint_limit_margin_rad=-0.1)
    with pytest.raises(ConfigError, match='safety.self_collision'):
        SafetyConfig(self_collision=1)
    with pytest.raises(ConfigError, match='safety.joint_limits'):
        SafetyConfig(joint_limits='yes')


@settings(max_examples=6, deadline=None)
@given(fractions, st.integers(0, 6))
def test_self_rows_are_the_hull_distances_and_their_derivatives(fraction, axis):
    """D of each self row is coal's hull distance; -A its gradient in q (pin.integrate)."""
    robot = _panda().controller.robot
    # A wide influence distance: many pairs are rows at any state.
    filt = SafetyFilter(robot, SafetyConfig(self_influence_distance_m=0.4))
    q = _state(robot, 0.1 + 0.8 * fraction)
    rows = filt.rows(_kinematics(robot, q), SphereObstacles.empty())
    self_rows = np.flatnonzero(rows.obstacle_index == ROW_SELF)
    assert len(self_rows) > 0
    cfg, eps = filt.config, 1e-6
    dq = np.zeros(robot.nv)
    dq[axis] = 1.0
    plus = pin.integrate(robot.model, q, eps * dq)
    minus = pin.integrate(robot.model, q, -eps * dq)
    for r in self_rows.tolist():
        a, b = int(rows.object_index[r]), int(rows.partner_index[r])
        d = float(rows.distance_m[r])
        assert d == pytest.approx(_pair_distance(filt, robot, q, a, b), abs=1e-8)
        assert d < cfg.self_influence_distance_m
        assert rows.min_self_distance_m <= d
        assert rows.b[r] == pytest.approx(cfg.gain_per_s * (d - cfg.self_margin_m), abs=1e-12)
        if d < 0.005:
            continue  # penetration depth is not smooth everywhere: the gradient is for d > 0
        fd = (
            _pair_distance(filt, robot, plus, a, b) - _pair_distance(filt, robot, minus, a, b)
        ) / (2 * eps)
        assert -rows.A[r] @ dq == pytest.approx(fd, abs=5e-5)


@settings(max_examples=4, deadline=None)
@given(fractions)
def test_self_rows_leave_the_sphere_rows_as_they_were(fraction):
    """The sphere rows with self rows on are those with them off, bit for bit."""
    robot = _panda().controller.robot
    q = _state(robot, 0.1 + 0.8 * fraction)
    data = _kinematics(robot, q)
    pin.framesForwardKinematics(robot.model, data, q)
    p = data.oMf[robot.ee_frame_id].translation + np.array([0.05, 0.0, 0.0])
    spheres = SphereObstacles(p[None, :], np.zeros((1, 3)), np.array([0.05]))
    on = SafetyFilter(robot, SafetyConfig(self_influence_distance_m=0.4)).rows(data, spheres)
    off = SafetyFilter(robot, SafetyConfig(self_collision=False)).rows(data, spheres)
    keep = on.obstacle_index != ROW_SELF
    assert np.array_equal(on.A[keep], off.A) and np.array_equal(on.b[keep], off.b)
    assert np.array_equal(on.object_index[keep], off.object_index)
    assert on.min_distance_m == off.min_distance_m
    assert off.partner_index is None and off.min_self_distance_m == np.inf


@settings(max_examples=4, deadline=None)
@given(near_ends)
def test_rows_of_every_kind_come_in_the_documented_order_and_as_each_alone(fraction):
    """Sphere, plane, self, then joint-limit rows; each kind as a filter with it alone makes it."""
    robot = _panda().controller.robot
    q = _state(robot, np.clip(fraction, 0.0, 1.0))
    data = _kinematics(robot, q)
    pin.framesForwardKinematics(robot.model, data, q)
    p = data.oMf[robot.ee_frame_id].translation + np.array([0.05, 0.0, 0.0])
    spheres = SphereObstacles(p[None, :], np.zeros((1, 3)), np.array([0.05]))
    plane = PlaneParams((0.0, 0.0, 1.0), float(p[2]) - 0.2)  # 0.2 m below the hand
    wide = {'influence_distance_m': 0.5, 'self_influence_distance_m': 0.4}
    rows = SafetyFilter(robot, SafetyConfig(**wide), plane).rows(data, spheres, q)
    kind = np.select(
        [rows.obstacle_index >= 0, rows.obstacle_index == -1, rows.obstacle_index == ROW_SELF],
        [0, 1, 2],
        3,
    )
    assert set(kind.tolist()) == {0, 1, 2, 3}  # this state has rows of every kind
    assert np.all(np.diff(kind) >= 0)
    assert np.all((rows.partner_index >= 0) == (kind == 2))
    off = {'self_collision': False, 'joint_limits': False}
    sphere_rows = SafetyFilter(robot, SafetyConfig(**wide, **off), plane).rows(data, spheres)
    self_rows = SafetyFilter(robot, SafetyConfig(**wide, joint_limits=False)).rows(data, spheres)
    limit_rows = SafetyFilter(robot, SafetyConfig(self_collision=False)).rows(
        data, SphereObstacles.empty(), q
    )
    alone = (
        (kind <= 1, sphere_rows, np.ones(sphere_rows.count, dtype=bool)),
        (kind == 2, self_rows, self_rows.obstacle_index == ROW_SELF),
        (kind == 3, limit_rows, limit_rows.obstacle_index == ROW_JOINT_LIMIT),
    )
    for mine, other, theirs in alone:
        assert np.array_equal(rows.A[mine], other.A[theirs])
        assert np.array_equal(rows.b[mine], other.b[theirs])
        assert np.array_equal(rows.distance_m[mine], other.distance_m[theirs])
        assert np.array_equal(rows.object_index[mine], other.object_index[theirs])


@settings(max_examples=8, deadline=None)
@given(near_ends, st.lists(st.floats(-1, 1), min_size=7, max_size=7).map(np.array))
def test_joint_limit_rows_hold_on_the_filtered_velocity(fraction, draws):
    robot = _panda().controller.robot
    filt = SafetyFilter(robot, SafetyConfig(self_collision=False))
    q = _state(robot, fraction)
    theta = robot.limits.lower_rad + fraction * (robot.limits.upper_rad - robot.limits.lower_rad)
    v_max = robot.limits.velocity_rad_s
    rows = filt.rows(_kinematics(robot, q), SphereObstacles.empty(), q)
    limit = rows.obstacle_index == ROW_JOINT_LIMIT
    assert np.all(limit)  # no sphere: only joint-limit rows
    cfg = filt.config
    hi = cfg.gain_per_s * (robot.limits.upper_rad - cfg.joint_limit_margin_rad - theta)
    lo = -cfg.gain_per_s * (theta - robot.limits.lower_rad - cfg.joint_limit_margin_rad)
    # Every joint whose barrier bound is within its speed limit has its row.
    expected = int(np.sum(hi < v_max) + np.sum(-lo < v_max))
    assert rows.count == expected
    nominal = draws * v_max
    J, P = _law_inputs(robot, q)
    out = filt.filter_velocity(rows, nominal, -v_max, v_max, J, P)
    assert np.all(np.abs(out.command) <= v_max + 1e-12)
    if not out.infeasible:
        assert np.all(out.command <= np.maximum(hi, -v_max) + 1e-7)
        assert np.all(out.command >= np.minimum(lo, v_max) - 1e-7)
    if np.all((nominal <= hi) & (nominal >= lo)):
        assert not out.changed  # the law's command holds every row: passed through


@settings(max_examples=5, deadline=None)
@given(near_ends, st.lists(st.floats(-1, 1), min_size=14, max_size=14).map(np.array))
def test_joint_limit_rows_hold_on_the_next_velocity_of_the_filtered_torque(fraction, draws):
    scenario = _panda('dynamic')
    robot = scenario.controller.robot
    filt = SafetyFilter(robot, SafetyConfig(self_collision=False))
    q = _state(robot, fraction)
    theta = robot.limits.lower_rad + fraction * (robot.limits.upper_rad - robot.limits.lower_rad)
    v = 0.5 * draws[:7]
    data = robot.create_data()
    pin.computeAllTerms(robot.model, data, q, v)
    rows = filt.rows(data, SphereObstacles.empty(), q, v)
    M, nle = data.M.copy(), data.nle.copy()
    tau_max = robot.limits.effort_nm
    tau = np.clip(nle + 20.0 * draws[7:], -tau_max, tau_max)
    T = scenario.controller.controller.control_period_s
    J, P = _law_inputs(robot, q)
    out = filt.filter_torque(rows, tau, tau_max, M, nle, v, T, J, P)
    assert np.all(np.abs(out.command) <= tau_max + 1e-12)
    v_next = v + T * np.linalg.solve(M, out.command - nle)
    cfg = filt.config
    hi = cfg.gain_per_s * (robot.limits.upper_rad - cfg.joint_limit_margin_rad - theta)
    lo = -cfg.gain_per_s * (theta - robot.limits.lower_rad - cfg.joint_limit_margin_rad)
    reach = np.maximum(robot.limits.velocity_rad_s, np.abs(v))
    if not out.infeasible:
        assert np.all(v_next[hi < reach] <= hi[hi < reach] + 1e-6)
        assert np.all(v_next[-lo < reach] >= lo[-lo < reach] - 1e-6)


def test_nothing_near_and_the_new_rows_off_change_nothing():
    """At the shipped start, no self pair or limit is near: no row, as with the options off."""
    scenario = _panda()
    robot = scenario.controller.robot
    q = scenario.plant.q0
    data = _kinematics(robot, q)
    on = SafetyFilter(robot, SafetyConfig()).rows(data, SphereObstacles.empty(), q)
    off = SafetyFilter(robot, SafetyConfig(self_collision=False, joint_limits=False)).rows(
        data, SphereObstacles.empty(), q
    )
    assert on.count == 0 and off.count == 0 and on.min_self_distance_m == np.inf


@settings(max_examples=4, deadline=None)
@given(fractions, st.lists(st.floats(-1, 1), min_size=7, max_size=7).map(np.array))
def test_self_rows_do_not_depend_on_the_broad_phases_memory(fraction, step):
    """Along a path, the rows of a filter that remembers its last measurements are a fresh one's.

    The broad phase skips a pair it last measured farther than d_i when its objects cannot have
    moved enough since; steps of up to 0.02 rad a joint both skip and re-measure pairs.
    """
    robot = _panda().controller.robot
    config = SafetyConfig(self_influence_distance_m=0.1)
    carried, fresh = SafetyFilter(robot, config), SafetyFilter(robot, config)
    q = _state(robot, 0.1 + 0.8 * fraction)
    for k in range(8):
        data = _kinematics(robot, q)
        a = carried.rows(data, SphereObstacles.empty())
        fresh._self_last[:, 24] = -np.inf  # forgets every measurement: each pair measured
        b = fresh.rows(data, SphereObstacles.empty())
        assert np.array_equal(a.A, b.A) and np.array_equal(a.b, b.b)
        assert np.array_equal(a.distance_m, b.distance_m)
        assert a.min_self_distance_m == b.min_self_distance_m
        q = pin.integrate(robot.model, q, 0.02 * step * (1 + k % 3))


@settings(max_examples=20, deadline=None)
@given(
    fractions,
    st.lists(st.floats(-1, 1), min_size=7, max_size=7).map(np.array),
    st.integers(0, 10_000),
)
def test_the_slab_along_the_last_normal_bounds_the_distance_and_is_it_where_measured(
    fraction, step, pick
):
    """The broad phase's second bound (``_safety_kernels._slab_gap``), against coal.

    At the placements coal measured, the slab between the two hulls along coal's normal is as
    wide as their distance (meshes and boxes: the support points are the hulls' vertices);
    after the arm moves, it is still below the distance coal measures there.
    """
    from collidability_ros.core.laws import _safety_kernels as kernels

    robot = _panda().controller.robot
    filt = SafetyFilter(robot, SafetyConfig())
    a, b = filt._self_pair_list[pick % len(filt._self_pair_list)]
    ka, kb = (int(filt._self_object_ids[k]) for k in (a, b))
    geometry = filt.geometry

    def measured(q):
        geom_data = geometry.geom_model.createData()
        data = robot.create_data()
        pin.updateGeometryPlacements(robot.model, data, geometry.geom_model, geom_data, q)
        Ma, Mb = geom_data.oMg[ka], geom_data.oMg[kb]
        result = coal.DistanceResult()
        d = coal.distance(
            geometry.hull(ka),
            coal.Transform3s(Ma.rotation, Ma.translation),
            geometry.hull(kb),
            coal.Transform3s(Mb.rotation, Mb.translation),
            _REQUEST,
            result,
        )
        placements = [np.ascontiguousarray(M.homogeneous[:3]) for M in (Ma, Mb)]
        return d, np.array(result.normal), placements

    def gap(placements, n_W):
        return kernels._slab_gap(*placements, n_W, filt._self_points, filt._self_point_start, a, b)

    q = _state(robot, 0.1 + 0.8 * fraction)
    d, n_W, placements = measured(q)
    if d <= 1e-6:
        return  # touching or overlapping: no separating direction to keep
    assert gap(placements, n_W) == pytest.approx(d, abs=1e-8)
    d_moved, _, moved = measured(pin.integrate(robot.model, q, 0.05 * step))
    assert gap(moved, n_W) <= d_moved + 1e-9

"""The safety filter (core/laws/safety.py): its rows, its two filters and the controller's use.

The rows are checked against what they claim to be, computed here from scratch: the signed
distance of the convex hull of each collision object to the sphere (coal, the object's own
placement from Pinocchio), its derivative by central differences through ``pin.integrate``,
and the mesh distance it bounds from below. The filtered commands are checked against the
rows and bounds they must hold, and against an independent QP solver (proxsuite) on the same
problem.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import coal
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pinocchio as pin
import proxsuite
import pytest

from collidability_ros.core.config.scenario import load_scenario
from collidability_ros.core.control.controller import RedundancyController
from collidability_ros.core.exceptions import ConfigError
from collidability_ros.core.laws.safety import (
    STATUS_DECELERATE,
    STATUS_HALT,
    STATUS_NONE,
    SafetyConfig,
    SafetyFilter,
    SafetyRows,
)
from collidability_ros.core.laws.task import compute_task_state
from collidability_ros.core.measures.plane import PlaneParams
from collidability_ros.core.model.obstacles import SphereObstacles

CONFIG = Path(__file__).resolve().parents[3] / 'config'
_SCENARIO = {}
# coal's GJK/EPA run to 1e-12 [m] (their default, 1e-6, overestimates a distance by up to
# ~1e-7 m): the filter's distances are exact, so they are compared with coal's at this
# tolerance.
_REQUEST = coal.DistanceRequest()
_REQUEST.gjk_tolerance = 1e-12
_REQUEST.epa_tolerance = 1e-12


def _panda(law: str = 'kinematic'):
    if law not in _SCENARIO:
        _SCENARIO[law] = load_scenario(CONFIG / f'panda_{law}.yaml')
    return _SCENARIO[law]


# The sphere and plane rows alone (the self rows are tested in test_safety_self.py): at some
# of the states drawn here two links are within the self influence distance.
_SPHERES = SafetyConfig(self_collision=False)


def _filter(config: SafetyConfig | None = None, plane: PlaneParams | None = None):
    robot = _panda().controller.robot
    return robot, SafetyFilter(robot, config or _SPHERES, plane)


def _state(robot, fraction: np.ndarray) -> np.ndarray:
    """A configuration inside the joint limits (fractions of each range, kept off the ends)."""
    lo, hi = robot.limits.lower_rad, robot.limits.upper_rad
    return robot.configuration(lo + (0.1 + 0.8 * fraction) * (hi - lo))


def _kinematics(robot, q: np.ndarray) -> pin.Data:
    data = robot.create_data()
    pin.computeJointJacobians(robot.model, data, q)
    return data


def _hull_distance(filt: SafetyFilter, robot, q, i: int, p_WO, radius: float, mesh=False):
    """Signed distance of object i (its hull, or its mesh) to a sphere, computed here."""
    geometry = filt.geometry
    data = robot.create_data()
    geom_data = geometry.geom_model.createData()
    pin.updateGeometryPlacements(robot.model, data, geometry.geom_model, geom_data, q)
    M = geom_data.oMg[i]
    shape = geometry.geom_model.geometryObjects[i].geometry if mesh else geometry.hull(i)
    return coal.distance(
        shape,
        coal.Transform3s(M.rotation, M.translation),
        coal.Sphere(radius),
        coal.Transform3s(np.eye(3), np.asarray(p_WO, float)),
        _REQUEST,
        coal.DistanceResult(),
    )


def _sphere_near(robot, q, link_index: int, offset: np.ndarray, radius: float, v=None):
    """One sphere at a link ellipsoid's centre plus an offset [m]."""
    data = robot.create_data()
    pin.framesForwardKinematics(robot.model, data, q)
    p = data.oMf[robot.ellipsoid_frame_ids[link_index]].translation + offset
    v = np.zeros(3) if v is None else v
    return SphereObstacles(p[None, :], np.asarray(v, float)[None, :], np.array([radius]))


unit = st.floats(0.0, 1.0)
fractions = st.lists(unit, min_size=7, max_size=7).map(np.array)
offsets = st.lists(st.floats(-0.25, 0.25), min_size=3, max_size=3).map(np.array)
links = st.integers(0, 7)


def test_config_errors_name_the_parameter():
    with pytest.raises(ConfigError, match='safety.margin_m'):
        SafetyConfig(influence_distance_m=0.1, margin_m=0.1)
    with pytest.raises(ConfigError, match='safety.gain_per_s'):
        SafetyConfig(gain_per_s=0.0)
    with pytest.raises(ConfigError, match='safety.task_weight'):
        SafetyConfig(task_weight=0.5)
    with pytest.raises(ConfigError, match='safety.influence_distance_m'):
        SafetyConfig(influence_distance_m=-1.0)


@settings(max_examples=40)
@given(fractions, links, offsets, st.floats(0.03, 0.1), st.integers(0, 6))
def test_rows_are_the_hull_distances_and_their_derivatives(fraction, link, offset, radius, axis):
    """D of each row is the hull's signed distance; -A is its gradient in q (pin.integrate)."""
    robot, filt = _filter()
    q = _state(robot, fraction)
    obstacles = _sphere_near(robot, q, link, offset, radius)
    rows = filt.rows(_kinematics(robot, q), obstacles)
    p_WO = obstacles.p_WO[0]
    eps = 1e-6
    for r in range(rows.count):
        i, d = int(rows.object_index[r]), float(rows.distance_m[r])
        assert d == pytest.approx(_hull_distance(filt, robot, q, i, p_WO, radius), abs=1e-9)
        # The hull contains the mesh: its distance is never above the mesh's.
        assert d <= _hull_distance(filt, robot, q, i, p_WO, radius, mesh=True) + 1e-7
        assert d < filt.config.influence_distance_m
        if d < 0.005:
            continue  # penetration depth is not smooth everywhere: the gradient is for d > 0
        dq = np.zeros(robot.nv)
        dq[axis] = 1.0
        plus = pin.integrate(robot.model, q, eps * dq)
        minus = pin.integrate(robot.model, q, -eps * dq)
        fd = (
            _hull_distance(filt, robot, plus, i, p_WO, radius)
            - _hull_distance(filt, robot, minus, i, p_WO, radius)
        ) / (2 * eps)
        assert -rows.A[r] @ dq == pytest.approx(fd, abs=2e-5)
        cfg = filt.config
        assert rows.b[r] == pytest.approx(cfg.gain_per_s * (d - cfg.margin_m), abs=1e-12)


@settings(max_examples=25)
@given(fractions, st.floats(0.05, 0.25), st.integers(0, 6))
def test_plane_rows_are_the_lowest_point_heights_and_their_derivatives(fraction, offset, axis):
    """A plane just below the arm: each row's d is the object's lowest support point height."""
    robot, filt = _filter(plane=PlaneParams((0.0, 0.0, 1.0), 0.0))
    q = _state(robot, fraction)
    geometry = filt.geometry

    def lowest(q_, i):
        data = robot.create_data()
        geom_data = geometry.geom_model.createData()
        pin.updateGeometryPlacements(robot.model, data, geometry.geom_model, geom_data, q_)
        M = geom_data.oMg[i]
        return float(np.min((geometry.support_points(i) @ M.rotation.T + M.translation)[:, 2]))

    # Below the lowest object beyond joint 1 (link 1's height does not change with q).
    objects = geometry.geom_model.geometryObjects
    heights = [lowest(q, i) for i in range(geometry.count) if objects[i].parentJoint >= 2]
    plane = PlaneParams((0.0, 0.0, 1.0), min(heights) - offset)
    filt = SafetyFilter(robot, _SPHERES, plane)
    rows = filt.rows(_kinematics(robot, q), SphereObstacles.empty())
    assert rows.count > 0 and np.all(rows.obstacle_index == -1)
    assert rows.min_distance_m <= offset + 1e-12
    eps = 1e-6
    dq = np.zeros(robot.nv)
    dq[axis] = 1.0
    for r in range(rows.count):
        i = int(rows.object_index[r])
        assert rows.distance_m[r] == pytest.approx(lowest(q, i) - plane.offset_m, abs=1e-12)
        plus = pin.integrate(robot.model, q, eps * dq)
        minus = pin.integrate(robot.model, q, -eps * dq)
        fd = (lowest(plus, i) - lowest(minus, i)) / (2 * eps)
        # The lowest vertex can change within the step only at ties: skip those.
        if abs(fd + rows.A[r] @ dq) > 1e-4:
            assert lowest(q, i) == pytest.approx(np.sort(_heights(geometry, robot, q, i))[1])
        else:
            assert -rows.A[r] @ dq == pytest.approx(fd, abs=1e-5)


def _heights(geometry, robot, q, i):
    data = robot.create_data()
    geom_data = geometry.geom_model.createData()
    pin.updateGeometryPlacements(robot.model, data, geometry.geom_model, geom_data, q)
    M = geom_data.oMg[i]
    return (geometry.support_points(i) @ M.rotation.T + M.translation)[:, 2]


def _proxsuite(H, f, A, b, lower, upper, C=None, l_c=None, u_c=None):
    """The same QP, solved by proxsuite (dense): an independent solver."""
    n = len(f)
    rows = A if C is None else np.vstack([A, C])
    lo = np.full(len(b), -1e20) if C is None else np.concatenate([np.full(len(b), -1e20), l_c])
    hi = b if C is None else np.concatenate([b, u_c])
    rows = np.vstack([rows, np.eye(n)])
    lo, hi = np.concatenate([lo, lower]), np.concatenate([hi, upper])
    qp = proxsuite.proxqp.dense.QP(n, 0, len(lo))
    qp.settings.eps_abs = 1e-10
    qp.init(H, f, None, None, rows, lo, hi)
    qp.solve()
    return qp.results.x, qp.results.info.status


def _law_inputs(robot, q):
    task = compute_task_state(
        robot.model, robot.create_data(), q, np.zeros(robot.nv), robot.ee_frame_id, False
    )
    J = task.J
    P = np.eye(robot.nv) - np.linalg.pinv(J) @ J
    return J, P


@settings(max_examples=40)
@given(
    fractions,
    links,
    offsets,
    st.floats(0.04, 0.1),
    st.lists(st.floats(-1, 1), min_size=10, max_size=10),
)
def test_filtered_velocity_holds_the_rows_and_bounds_and_is_the_qp_optimum(
    fraction, link, offset, radius, draws
):
    robot, filt = _filter()
    q = _state(robot, fraction)
    draws = np.array(draws)
    v_O = 0.3 * draws[7:10]
    obstacles = _sphere_near(robot, q, link, offset, radius, v_O)
    rows = filt.rows(_kinematics(robot, q), obstacles)
    v_max = robot.limits.velocity_rad_s
    lower, upper = -v_max * (0.2 + 0.8 * np.abs(draws[:7])), v_max
    nominal = np.clip(draws[:7] * v_max, lower, upper)
    J, P = _law_inputs(robot, q)
    out = filt.filter_velocity(rows, nominal, lower, upper, J, P)
    assert np.all(out.command >= lower) and np.all(out.command <= upper)
    excess = rows.A @ out.command - rows.b if rows.count else np.zeros(1)
    if not out.infeasible:
        assert np.all(excess <= 1e-7)
    assert out.max_violation_m_s == pytest.approx(max(0.0, float(np.max(excess))), abs=1e-9)
    if not out.changed:
        assert out.command is nominal and out.status == STATUS_NONE
        assert np.all(excess <= 1e-9)
        return
    assert out.status == (STATUS_HALT if out.infeasible else STATUS_DECELERATE)
    if out.infeasible:
        # Least violation within the bounds: no worse than the law's own command (up to the
        # solver's tolerance).
        own = max(0.0, float(np.max(rows.A @ nominal - rows.b)))
        assert out.max_violation_m_s <= own + 1e-8 * (1.0 + own)
        return
    H = filt.config.task_weight * J.T @ J + P.T @ P + 1e-6 * np.eye(robot.nv)
    x, _ = _proxsuite(H, -H @ nominal, rows.A, rows.b, lower, upper)
    cost = lambda y: 0.5 * (y - nominal) @ H @ (y - nominal)  # noqa: E731
    assert cost(out.command) <= cost(x) * (1 + 1e-6) + 1e-9
    assert np.allclose(out.command, x, atol=1e-5)


def test_far_spheres_leave_the_command_as_it_is():
    robot, filt = _filter()
    q = _panda().plant.q0
    far = SphereObstacles(np.array([[3.0, 3.0, 3.0]]), np.zeros((1, 3)), np.array([0.1]))
    rows = filt.rows(_kinematics(robot, q), far)
    assert rows.count == 0 and rows.min_distance_m == np.inf
    nominal = np.linspace(-0.5, 0.5, robot.nv)
    J, P = _law_inputs(robot, q)
    v_max = robot.limits.velocity_rad_s
    out = filt.filter_velocity(rows, nominal, -v_max, v_max, J, P)
    assert out.command is nominal and not out.changed and out.status == STATUS_NONE


@settings(max_examples=30)
@given(
    fractions,
    links,
    offsets,
    st.floats(0.04, 0.1),
    st.lists(st.floats(-1, 1), min_size=17, max_size=17),
)
def test_filtered_torque_holds_the_rows_of_the_next_velocity_and_the_bounds(
    fraction, link, offset, radius, draws
):
    scenario = _panda('dynamic')
    robot = scenario.controller.robot
    filt = SafetyFilter(robot, _SPHERES)
    draws = np.array(draws)
    q = _state(robot, fraction)
    v = 0.5 * draws[:7]
    obstacles = _sphere_near(robot, q, link, offset, radius, 0.3 * draws[14:17])
    data = robot.create_data()
    pin.computeAllTerms(robot.model, data, q, v)
    rows = filt.rows(data, obstacles)
    M, nle = data.M.copy(), data.nle.copy()
    tau_max = robot.limits.effort_nm
    tau = np.clip(nle + 20.0 * draws[7:14], -tau_max, tau_max)
    T = scenario.controller.controller.control_period_s
    J, P = _law_inputs(robot, q)
    a_lo, a_hi = np.full(robot.nv, -50.0), np.full(robot.nv, 50.0)
    out = filt.filter_torque(rows, tau, tau_max, M, nle, v, T, J, P, (a_lo, a_hi))
    assert np.all(np.abs(out.command) <= tau_max + 1e-12)
    a = np.linalg.solve(M, out.command - nle)
    v_next = v + T * a
    if out.changed:
        assert np.all(a >= a_lo - 1e-6) and np.all(a <= a_hi + 1e-6)
    if not out.infeasible and rows.count:
        assert np.all(rows.A @ v_next <= rows.b + 1e-6)
    if not out.changed:
        assert out.command is tau


@settings(max_examples=25)
@given(
    st.floats(0.0, 0.1),
    st.floats(-0.05, 0.05),
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    st.lists(st.floats(-1, 1), min_size=7, max_size=7),
)
def test_a_sphere_driven_into_the_fixed_base_makes_the_step_infeasible(gap, y, velocity, draws):
    """The base moves with no joint: never a row, but a sphere breaking its barrier is reported.

    Expected from coal here: the hull's distance ``d`` and normal ``n`` (from the base towards
    the sphere), the barrier's excess ``-(gamma (d - d_s) + n^T v_O)``; both filters report
    infeasible (Servo's halt) exactly when it is positive, and leave the command as the law's
    when no other row binds.
    """
    scenario = _panda('dynamic')
    robot = scenario.controller.robot
    filt = SafetyFilter(robot, _SPHERES)
    cfg = filt.config
    q = scenario.plant.q0
    objects = filt.geometry.geom_model.geometryObjects
    base = next(i for i, o in enumerate(objects) if o.parentJoint == 0)
    radius = 0.05
    lowest_x = float(filt.geometry.support_points(base)[:, 0].min())  # its back, at q's pose
    p_WO = np.array([lowest_x - radius - gap - 0.005, y, 0.05])
    v_WO = 0.5 * np.array(velocity)
    result = coal.DistanceResult()
    M = pin.SE3.Identity()
    d = coal.distance(
        filt.geometry.hull(base),
        coal.Transform3s(M.rotation, M.translation),
        coal.Sphere(radius),
        coal.Transform3s(np.eye(3), p_WO),
        _REQUEST,
        result,
    )
    excess = -(cfg.gain_per_s * (d - cfg.margin_m) + np.asarray(result.normal) @ v_WO)
    obstacles = SphereObstacles(p_WO[None, :], v_WO[None, :], np.array([radius]))
    data = robot.create_data()
    v = np.zeros(robot.nv)
    pin.computeAllTerms(robot.model, data, q, v)
    rows = filt.rows(data, obstacles)
    assert not np.any(rows.object_index == base)
    assert rows.min_distance_m <= d + 1e-9
    assert rows.unheld_m_s == pytest.approx(max(excess, 0.0), abs=1e-9)
    if abs(excess) < 1e-5:
        return  # at the threshold: either report is right
    J, P = _law_inputs(robot, q)
    v_max = robot.limits.velocity_rad_s
    nominal = 0.2 * np.array(draws)
    tau_max = robot.limits.effort_nm
    tau = np.clip(data.nle + 5.0 * np.array(draws), -tau_max, tau_max)
    T = scenario.controller.controller.control_period_s
    for out in (
        filt.filter_velocity(rows, nominal, -v_max, v_max, J, P),
        filt.filter_torque(rows, tau, tau_max, data.M, data.nle, v, T, J, P),
    ):
        assert out.infeasible is bool(excess > 0)
        if excess > 0:
            assert out.status == STATUS_HALT
            assert out.max_violation_m_s >= excess - 1e-9
        if rows.count == 0:
            assert out.command is out.nominal


def test_a_sphere_faster_than_the_bounds_allow_gives_the_least_violation_within_them():
    robot, filt = _filter()
    q = _panda().plant.q0
    # A sphere beside link 4 (+y of its centre) driving into it at 2 m/s; joint speeds bounded
    # at 0.05 rad/s: no command within the bounds can keep it off.
    fast = _sphere_near(robot, q, 3, np.array([0.0, 0.15, 0.0]), 0.05, np.array([0.0, -2.0, 0.0]))
    rows = filt.rows(_kinematics(robot, q), fast)
    assert rows.count > 0
    v_max = np.full(robot.nv, 0.05)
    J, P = _law_inputs(robot, q)
    nominal = np.zeros(robot.nv)
    out = filt.filter_velocity(rows, nominal, -v_max, v_max, J, P)
    assert out.infeasible and out.status == STATUS_HALT
    assert np.all(np.abs(out.command) <= v_max + 1e-12)
    assert out.max_violation_m_s < float(np.max(rows.A @ nominal - rows.b))


@settings(max_examples=30)
@given(st.lists(st.floats(-1, 1), min_size=7, max_size=7), st.floats(0.1, 0.9))
def test_a_row_no_command_can_hold_leaves_the_others_hard(draws, level):
    """A row hopeless within the bounds leaves the others hard and is broken least.

    (A sphere faster than its object can retreat must not let the other spheres in.)
    """
    robot, filt = _filter()
    q = _panda().plant.q0
    nv = robot.nv
    v_max = np.full(nv, 1.0)
    # Row 0 asks qdot_0 <= -10 (hopeless at |qdot| <= 1); row 1 asks qdot_1 <= -level;
    # row 2, on two other joints, qdot_2 + qdot_3 <= level.
    A = np.zeros((3, nv))
    A[0, 0], A[1, 1], A[2, 2], A[2, 3] = 1.0, 1.0, 1.0, 1.0
    b = np.array([-10.0, -level, level])
    rows = SafetyRows(A, b, np.full(3, 0.01), np.arange(3), np.zeros(3, int), 0.01)
    nominal = np.clip(np.array(draws) + np.array([0, 1, 1, 1, 0, 0, 0]), -1.0, 1.0)
    J, P = _law_inputs(robot, q)
    out = filt.filter_velocity(rows, nominal, -v_max, v_max, J, P)
    assert out.infeasible and out.status == STATUS_HALT
    assert np.all(np.abs(out.command) <= v_max + 1e-12)
    excess = A @ out.command - b
    assert excess[1] <= 1e-7 and excess[2] <= 1e-7  # held, though row 0 is not
    assert out.command[0] == pytest.approx(-1.0, abs=1e-6)  # row 0 broken least
    assert out.max_violation_m_s == pytest.approx(9.0, abs=1e-6)


def test_the_controller_without_a_sphere_near_is_the_law_bit_for_bit():
    """Safety on with nothing within d_i: the same command as safety off, bit for bit."""
    scenario = _panda()
    cfg = scenario.controller.controller
    robot = scenario.controller.robot
    q, v = scenario.plant.q0, np.zeros(robot.nv)
    far = SphereObstacles(np.array([[3.0, 3.0, 3.0]]), np.zeros((1, 3)), np.array([0.1]))
    off = RedundancyController(robot, dataclasses.replace(cfg, safety=None))
    on = RedundancyController(robot, dataclasses.replace(cfg, safety=SafetyConfig(plane=False)))
    for k in range(5):
        a, b = off.step(0.004 * k, q, v, far), on.step(0.004 * k, q, v, far)
        assert np.array_equal(a.command, b.command)
        assert a.safety is None and b.safety.status == STATUS_NONE
        q = pin.integrate(robot.model, q, a.command * 0.004)


# A hard problem on which DAQP stops cycling (exit flag -2), captured from the Panda sweep's
# dynamic scene 12 with the conventional measure and the filter: 21 sphere and self rows, some
# near parallel and three orders of magnitude apart in scale, then the law's 7 two-sided rows.
_CYCLING = Path(__file__).parent / 'data' / 'daqp_cycles.npz'
_CYCLING_ROWS = 21


def test_a_problem_daqp_cycles_on_is_solved_the_relaxed_way_within_the_bounds():
    import daqp

    from collidability_ros.core.laws import safety

    p = np.load(_CYCLING)
    H, f, C, hi, lo = (p[k] for k in ('H', 'f', 'C', 'hi', 'lo'))
    n = len(f)
    assert daqp.solve(H, f, C, hi, lo)[2] == -2  # the case this test is about
    # proxsuite (independent) finds the hard problem infeasible.
    rows = np.vstack([np.eye(n), C])
    qp = proxsuite.proxqp.dense.QP(n, 0, len(lo))
    qp.init(H, f, None, None, rows, np.maximum(lo, -1e20), np.minimum(hi, 1e20))
    qp.solve()
    assert qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_PRIMAL_INFEASIBLE
    x, infeasible = safety._solve(safety._safety_kernels(), H, f, C, hi, lo, _CYCLING_ROWS, False)
    assert infeasible
    assert np.all(x >= lo[:n] - 1e-9) and np.all(x <= hi[:n] + 1e-9)
    law_rows = C[_CYCLING_ROWS:] @ x
    assert np.all(law_rows >= lo[n + _CYCLING_ROWS :] - 1e-6)
    assert np.all(law_rows <= hi[n + _CYCLING_ROWS :] + 1e-6)


@pytest.mark.parametrize('flag', [-2, -4])
def test_a_feasible_problem_daqp_stops_on_unfinished_is_still_solved_exactly(monkeypatch, flag):
    """DAQP cycling or at its iteration limit on a problem that has a solution: the optimum."""
    import daqp

    from collidability_ros.core.laws import safety

    robot, filt = _filter()
    q = _panda().plant.q0
    nv = robot.nv
    v_max = np.full(nv, 1.0)
    # Two rows the law's command breaks and a command within the bounds can hold.
    A = np.zeros((2, nv))
    A[0, 1], A[1, 2], A[1, 3] = 1.0, 1.0, 1.0
    b = np.array([-0.3, 0.4])
    rows = SafetyRows(A, b, np.full(2, 0.01), np.arange(2), np.zeros(2, int), 0.01)
    nominal = np.array([0.2, 0.5, 0.6, 0.5, -0.1, 0.0, 0.3])
    J, P = _law_inputs(robot, q)
    calls = []

    def first_unfinished(*args):
        calls.append(len(args[1]))
        out = daqp.solve(*args)
        return (out[0], out[1], flag, out[3]) if len(calls) == 1 else out

    solver = type('Daqp', (), {'solve': staticmethod(first_unfinished)})
    monkeypatch.setattr(safety, 'daqp', solver)
    out = filt.filter_velocity(rows, nominal, -v_max, v_max, J, P)
    assert len(calls) >= 2 and calls[0] == nv  # the hard problem first, then the relaxed one
    assert not out.infeasible and out.status == STATUS_DECELERATE
    assert np.all(A @ out.command - b <= 1e-7)
    H = filt.config.task_weight * J.T @ J + P.T @ P + 1e-6 * np.eye(nv)
    x, _ = _proxsuite(H, -H @ nominal, A, b, -v_max, v_max)
    assert np.allclose(out.command, x, atol=1e-5)


# A relaxed problem (step 1) that DAQP calls infeasible though it has a solution, captured from
# the Kinova sweep's dynamic scene 113 with the filter alone: the torque law's cost on
# M^-1 dtau has a diagonal up to ~2e11 (the light wrist) with the slack's weight above it;
# 3 sphere rows sharing the slack, then the law's 6 acceleration rows.
_COST_SCALE = Path(__file__).parent / 'data' / 'daqp_cost_scale.npz'
_COST_SCALE_ROWS = 3


def test_a_relaxed_problem_daqp_misjudges_by_its_cost_scale_is_still_solved():
    import daqp

    from collidability_ros.core.laws import safety

    p = np.load(_COST_SCALE)
    H, f, C, hi, lo = (p[k] for k in ('H', 'f', 'C', 'hi', 'lo'))
    n_t, m = len(f), _COST_SCALE_ROWS  # the variables with the shared slack, the sphere rows
    n = n_t - 1
    assert daqp.solve(H, f, C, hi, lo)[2] == -1  # the case this test is about
    # proxsuite (independent) solves the same step 1.
    qp = proxsuite.proxqp.dense.QP(n_t, 0, len(lo))
    qp.settings.eps_abs = 1e-9
    qp.init(H, f, None, None, np.vstack([np.eye(n_t), C]), np.maximum(lo, -1e20), hi)
    qp.solve()
    assert qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
    t_star = qp.results.x[n]
    x, infeasible = safety._solve(safety._safety_kernels(), H, f, C, hi, lo, m, True)
    assert infeasible and x.shape == (n,)
    assert np.all(x >= lo[:n] - 1e-9) and np.all(x <= hi[:n] + 1e-9)  # the torque bound
    law_rows = C[m:, :n] @ x
    assert np.all(law_rows >= lo[n_t + m :] - 1e-6) and np.all(law_rows <= hi[n_t + m :] + 1e-6)
    # The sphere rows broken no more than step 1's least worst excess.
    excess = C[:m, :n] @ x - hi[n_t : n_t + m]
    assert np.max(excess) <= t_star + 1e-6


@settings(max_examples=20)
@given(fractions, st.lists(st.floats(-1, 1), min_size=7, max_size=7), st.floats(1.5, 10.0))
def test_a_braking_row_the_torque_bound_cannot_meet_is_met_as_closely_as_it_allows(
    fraction, draws, beyond
):
    """The law's acceleration rows past what the torque bound gives: broken least, no error.

    Joint 1 is asked to accelerate ``beyond`` times more than any torque within the bound can
    make it (a joint braking towards its limit too late); a sphere row on joint 2 breaks too.
    Expected, in closed form: the largest ``(M^-1 (tau - N))_0`` over the torque box has every
    ``tau_j`` at ``tau_max_j sign((M^-1)_0j)``.
    """
    scenario = _panda('dynamic')
    robot = scenario.controller.robot
    filt = SafetyFilter(robot, _SPHERES)
    q = _state(robot, fraction)
    v = 0.3 * np.array(draws)
    data = robot.create_data()
    pin.computeAllTerms(robot.model, data, q, v)
    M, nle = data.M.copy(), data.nle.copy()
    M_inv = np.linalg.inv(M)
    tau_max = robot.limits.effort_nm
    a0_max = M_inv[0] @ (tau_max * np.sign(M_inv[0]) - nle)
    a_lo, a_hi = np.full(robot.nv, -1e4), np.full(robot.nv, 1e4)
    a_lo[0] = beyond * abs(a0_max) + 1.0
    A = np.zeros((1, robot.nv))
    A[0, 1] = 1.0
    rows = SafetyRows(A, np.array([-0.5]), np.full(1, 0.01), np.arange(1), np.zeros(1, int), 0.01)
    T = scenario.controller.controller.control_period_s
    J, P = _law_inputs(robot, q)
    out = filt.filter_torque(rows, np.zeros(robot.nv), tau_max, M, nle, v, T, J, P, (a_lo, a_hi))
    assert out.infeasible
    assert np.all(np.abs(out.command) <= tau_max + 1e-9)
    a = M_inv @ (out.command - nle)
    assert a[0] == pytest.approx(a0_max, rel=1e-6, abs=1e-6)

"""The measures' compiled kernels (core/measures/_kernels.py) against plain references.

The measures run in compiled loops. These references are written here from the documented
formulas, deliberately naive (one pair, one column at a time, numpy linear algebra) and share no
code with the kernels; they are evaluated on random scenes of the paper arm and of the Panda.
The plane and self-collision loops are checked in test_plane.py and test_self_collision.py.
"""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.measures.collidability import (
    CollidabilityParams,
    Region,
    collidability,
    primary_motion,
)
from collidability_ros.core.measures.manipulability import manipulability
from collidability_ros.core.model.hessian import point_hessian
from collidability_ros.core.model.obstacles import SphereObstacles
from collidability_ros.core.model.robot import RobotModel, paper_arm_urdf_path

PANDA_URDF = (
    Path(pin.__file__).parents[4]
    / 'share/example-robot-data/robots/panda_description/urdf/panda.urdf'
)


def robots():
    yield RobotModel.from_urdf(paper_arm_urdf_path(), 'ee', None)
    if PANDA_URDF.is_file():
        # Fingers locked (the second is a <mimic>, which must never move freely).
        fingers = {'panda_finger_joint1': 0.02}
        yield RobotModel.from_urdf(PANDA_URDF, 'panda_hand', None, locked_joints=fingers)


ROBOTS = list(robots())


def smoothstep_down(s):
    return 1.0 - 3.0 * s**2 + 2.0 * s**3


def reference_pair(u, w, semi, speed, params):
    """(region, value, distance, phi) of one pair, straight from the module docstring."""
    eps, c_max = params.distance_floor_m, 1.0 / params.distance_floor_m
    n = np.linalg.norm(u)
    cos_angle = np.dot(w, -u) / (np.linalg.norm(w) * n) if np.linalg.norm(w) > 0 else -1.0
    phi = np.arccos(np.clip(cos_angle, -1.0, 1.0)) - np.arcsin(min(1.0, 1.0 / n))
    if n <= 1.0:
        return Region.CONTACT, c_max * (2.0 - n), 0.0, phi
    if phi <= 0.0:
        # First root of |u + t w|^2 = 1; the distance is t |v_c| (v_c = semi * w in E).
        A, B, C = w @ w, 2.0 * u @ w, u @ u - 1.0
        t = (-B - np.sqrt(max(B * B - 4.0 * A * C, 0.0))) / (2.0 * A)
        region, distance = Region.CONE, t * speed
        value = 1.0 / np.hypot(distance, eps)
    else:
        # Grazing ray: -u turned by alpha towards w in the plane of u and w; the tangent
        # point is sqrt(n^2 - 1) away from u along it (normalised units).
        u_hat = u / n
        e = w - (w @ u_hat) * u_hat
        e /= np.linalg.norm(e)
        alpha = np.arcsin(1.0 / n)
        ray = -np.cos(alpha) * u_hat + np.sin(alpha) * e
        distance = np.linalg.norm(semi * ray * np.sqrt(n * n - 1.0))
        if phi <= params.phi_max_rad:
            region = Region.SPLINE
            value = smoothstep_down(phi / params.phi_max_rad) / np.hypot(distance, eps)
        else:
            region, value = Region.FAR, 0.0
    if speed < params.still_speed_m_s:
        x = speed / params.still_speed_m_s
        region, value = Region.STILL, value * x * x * (3.0 - 2.0 * x)
    return region, value, distance, phi


def random_scene(robot, rng, count):
    q = pin.randomConfiguration(robot.model)
    data = robot.create_data()
    kin = robot.ellipsoid_kinematics(data, q)
    J = pin.getFrameJacobian(robot.model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
    target = kin.p_WC[rng.integers(0, len(kin.a), count)] + rng.normal(0, 0.1, (count, 3))
    start = target + rng.normal(0, 1.0, (count, 3)) * rng.choice([0.1, 1.0], (count, 1))
    velocity = (target - start) * rng.uniform(0.5, 2.0) + rng.normal(0, 0.3, (count, 3))
    obstacles = SphereObstacles(start, velocity, rng.uniform(0.02, 0.3, count))
    return q, kin, J, obstacles


@pytest.mark.parametrize('robot', ROBOTS, ids=lambda r: r.ee_frame)
@pytest.mark.parametrize('gradient', ['exact', 'paper'])
def test_pairs_match_plain_reference(robot, gradient):
    rng = np.random.default_rng(7)
    seen = set()
    for _ in range(40):
        _, kin, J, obstacles = random_scene(robot, rng, int(rng.integers(1, 9)))
        params = CollidabilityParams(phi_max_rad=rng.uniform(0.3, 1.4), gradient=gradient)
        motion = primary_motion(J[:3], J[3:], rng.normal(0, 0.5, 3), 0.01)
        result = collidability(kin, obstacles, motion, params)
        total = 0.0
        for i in range(len(kin.a)):
            v_link = kin.J_lin[i] @ motion.qdot_d
            for j in range(obstacles.count):
                r = obstacles.radius[j]
                semi = np.array([kin.a[i] + r, kin.b[i] + r, kin.b[i] + r])
                x_E = kin.R_WE[i].T @ (obstacles.p_WO[j] - kin.p_WC[i])
                v_E = kin.R_WE[i].T @ (obstacles.v_WO[j] - v_link)
                region, value, distance, phi = reference_pair(
                    x_E / semi, v_E / semi, semi, np.linalg.norm(v_E), params
                )
                total += value
                got = result.pairs
                if region != Region.CONTACT:  # phi is not defined inside
                    assert got.miss_angle_rad[i, j] == pytest.approx(phi, abs=1e-7)
                near_boundary = min(abs(phi), abs(phi - params.phi_max_rad)) < 1e-7
                if near_boundary:
                    continue
                seen.add(region)
                assert got.region[i, j] == region
                assert got.value[i, j] == pytest.approx(value, rel=1e-9, abs=1e-12)
                if region in (Region.CONE, Region.SPLINE):
                    assert got.predicted_distance_m[i, j] == pytest.approx(distance, rel=1e-9)
        assert result.value == pytest.approx(total, rel=1e-9, abs=1e-12)
    assert {Region.CONE, Region.SPLINE, Region.FAR, Region.CONTACT} <= seen


def reference_paper_gradient(kin, obstacles, motion, params):
    """Eq. 35-39: dC/dq moving only the predicted (or grazing) contact point with the link."""
    result = collidability(kin, obstacles, motion, params)
    eps, phi_max = params.distance_floor_m, params.phi_max_rad
    grad = np.zeros(kin.J_lin.shape[-1])
    for i in range(len(kin.a)):
        R = kin.R_WE[i]
        v_link = kin.J_lin[i] @ motion.qdot_d
        for j in range(obstacles.count):
            region = result.pairs.region[i, j]
            r = obstacles.radius[j]
            semi = np.array([kin.a[i] + r, kin.b[i] + r, kin.b[i] + r])
            link_semi = np.array([kin.a[i], kin.b[i], kin.b[i]])
            x_c = obstacles.p_WO[j] - kin.p_WC[i]
            v_c = obstacles.v_WO[j] - v_link
            u, w = R.T @ x_c / semi, R.T @ v_c / semi
            n = np.linalg.norm(u)
            if region == Region.CONTACT:
                # dc/dx_c of c_max (2 - |u|); the link centre moves against x_c.
                force = -(-(1.0 / eps) * R @ (u / n / semi))
                grad += kin.J_lin[i].T @ force
                continue
            if region not in (Region.CONE, Region.SPLINE):
                continue
            w_hat = w / np.linalg.norm(w)
            if region == Region.CONE:
                uw = u @ w_hat
                tau = -uw - np.sqrt(max(uw * uw - (n * n - 1.0), 0.0))
                d = tau * np.linalg.norm(semi * w_hat)
                point = u + tau * w_hat
                # d grows as the point moves along v_c: dc/dd times the unit v_c (world).
                direction = R @ (semi * w_hat)
                force = (-d / np.hypot(d, eps) ** 3) * direction / np.linalg.norm(direction)
            else:
                u_hat = u / n
                e = w_hat - (w_hat @ u_hat) * u_hat
                e /= np.linalg.norm(e)
                alpha = np.arcsin(1.0 / n)
                ray = -np.cos(alpha) * u_hat + np.sin(alpha) * e
                rho = np.sqrt(n * n - 1.0)
                point = u + rho * ray
                phi = result.pairs.miss_angle_rad[i, j]
                s = phi / phi_max
                dh_dphi = (-6.0 * s + 6.0 * s * s) / phi_max
                g0 = 1.0 / np.hypot(rho * np.linalg.norm(semi * ray), eps)
                # d(phi)/d(point) in normalised units, mapped to world by Q^T = R diag(1/semi).
                dphi = -(w_hat - (w_hat @ ray) * ray) / (rho * np.sin(phi))
                force = g0 * dh_dphi * (R @ (dphi / semi))
            r_point = R @ (link_semi * point)
            grad += kin.J_lin[i].T @ force + kin.J_ang[i].T @ np.cross(r_point, force)
    return result.gradient, grad


@pytest.mark.parametrize('robot', ROBOTS, ids=lambda r: r.ee_frame)
def test_paper_gradient_matches_plain_reference(robot):
    rng = np.random.default_rng(11)
    params = CollidabilityParams(phi_max_rad=1.0, gradient='paper')
    for _ in range(30):
        _, kin, J, obstacles = random_scene(robot, rng, 4)
        motion = primary_motion(J[:3], J[3:], rng.normal(0, 0.5, 3), 0.0, with_derivative=False)
        got, want = reference_paper_gradient(kin, obstacles, motion, params)
        np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-9 * (1 + np.abs(want).max()))


@pytest.mark.parametrize('robot', ROBOTS, ids=lambda r: r.ee_frame)
def test_primary_motion_and_its_derivative(robot):
    """qdot_d is the damped pseudoinverse solution; d qdot_d/dq matches central differences."""
    rng = np.random.default_rng(3)
    data = robot.create_data()

    def jacobian(q):
        pin.computeJointJacobians(robot.model, data, q)
        pin.updateFramePlacements(robot.model, data)
        return pin.getFrameJacobian(robot.model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)

    for damping in (0.0, 0.05):
        q = pin.randomConfiguration(robot.model)
        xdot_d = rng.normal(0, 0.5, 3)
        J = jacobian(q)
        motion = primary_motion(J[:3], J[3:], xdot_d, damping)
        Jt = J[:3]
        want = Jt.T @ np.linalg.solve(Jt @ Jt.T + damping**2 * np.eye(3), xdot_d)
        np.testing.assert_allclose(motion.qdot_d, want, rtol=1e-9, atol=1e-12)
        fd = np.zeros((robot.nv, robot.nv))
        for k in range(robot.nv):
            dq = np.zeros(robot.nv)
            dq[k] = 1e-6
            plus = jacobian(pin.integrate(robot.model, q, dq))
            minus = jacobian(pin.integrate(robot.model, q, -dq))
            fd[:, k] = (
                primary_motion(plus[:3], plus[3:], xdot_d, damping, False).qdot_d
                - primary_motion(minus[:3], minus[3:], xdot_d, damping, False).qdot_d
            ) / 2e-6
        scale = 1.0 + np.abs(fd).max()
        np.testing.assert_allclose(motion.dqdot_d_dq, fd, atol=1e-5 * scale)


def test_manipulability_against_numpy_formula():
    rng = np.random.default_rng(9)
    for n in (3, 4, 7):
        J, J_ang = rng.normal(size=(3, n)), rng.normal(size=(3, n))
        result = manipulability(J, J_ang)
        A = J @ J.T
        H_value = np.sqrt(np.linalg.det(A))
        G = np.linalg.solve(A, J)
        # dH/dq_k = H sum_j G[:, j] . d J[:, j]/d q_k, with the tensor of point_hessian.
        dJ = point_hessian(J, J_ang)  # (3, n, n): d J[:, j] / d q_k
        want = H_value * np.einsum('rj,rjk->k', G, dJ)
        assert result.value == pytest.approx(H_value, rel=1e-12)
        np.testing.assert_allclose(result.gradient, want, rtol=1e-10, atol=1e-12)


def test_non_contiguous_and_integer_inputs_are_accepted():
    J = np.asfortranarray(np.arange(12, dtype=float).reshape(3, 4) % 5 + np.eye(3, 4))
    J_ang = np.ones((3, 4), dtype=int)
    motion = primary_motion(J, J_ang, [0.1, 0.2, 0.3])
    again = primary_motion(np.ascontiguousarray(J), J_ang.astype(float), np.array([0.1, 0.2, 0.3]))
    np.testing.assert_array_equal(motion.dqdot_d_dq, again.dqdot_d_dq)
    assert (
        manipulability(J, J_ang).value
        == manipulability(np.ascontiguousarray(J), 1.0 * J_ang).value
    )

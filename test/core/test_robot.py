"""Robot model: ellipsoid kinematics against Pinocchio, fitting helpers, errors."""

import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.exceptions import ModelError
from collidability_ros.core.robot import (
    LinkEllipsoid,
    RobotModel,
    fit_ellipsoid_between_joints,
    fit_ellipsoids_from_collision,
    paper_arm_urdf_path,
)

ROBOT = RobotModel.from_urdf(paper_arm_urdf_path(), 'ee', None)


def test_paper_arm_matches_the_paper():
    model = ROBOT.model
    assert model.nq == 4
    for j in range(1, 5):
        inertia = model.inertias[j]
        assert inertia.mass == pytest.approx(10.0)
        assert inertia.inertia[1, 1] == pytest.approx(5 / 6) and inertia.inertia[
            2, 2
        ] == pytest.approx(5 / 6)
    data = ROBOT.create_data()
    pin.framesForwardKinematics(model, data, np.zeros(4))
    assert np.allclose(data.oMf[ROBOT.ee_frame_id].translation, [4.0, 0.0, 0.0])


def test_ellipsoid_centre_jacobian_matches_finite_differences():
    q = np.random.default_rng(7).uniform(-np.pi, np.pi, ROBOT.nq)
    kin = ROBOT.ellipsoid_kinematics(ROBOT.create_data(), q)
    step = 1e-7
    for k in range(ROBOT.nv):
        dq = np.zeros(ROBOT.nv)
        dq[k] = step
        plus = ROBOT.ellipsoid_kinematics(ROBOT.create_data(), pin.integrate(ROBOT.model, q, dq))
        assert np.allclose((plus.p_WC - kin.p_WC) / step, kin.J_lin[:, :, k], atol=1e-5)


def test_fit_between_joints_contains_the_link_segment():
    for ell in fit_ellipsoid_between_joints(ROBOT.model, radius_m=0.05):
        # Both ends of the 1 m segment, 5 cm off axis, lie inside: (h/a)^2 + (r/b)^2 <= 1.
        assert (0.5 / ell.a) ** 2 + (0.05 / ell.b) ** 2 <= 1.0 + 1e-12
        assert np.allclose(ell.p_LC, [0.5, 0.0, 0.0]) and np.allclose(ell.axis_L, [1, 0, 0])


def test_fit_from_collision_contains_the_cylinders():
    ells = fit_ellipsoids_from_collision(paper_arm_urdf_path())
    assert len(ells) == 4
    for ell in ells:
        assert abs(ell.axis_L[0]) == pytest.approx(1.0, abs=1e-9)
        assert (0.5 / ell.a) ** 2 + (0.05 / ell.b) ** 2 <= 1.0 + 1e-9


def test_errors_name_the_problem():
    with pytest.raises(ModelError, match='unknown end-effector frame'):
        RobotModel.from_urdf(paper_arm_urdf_path(), 'nose', None)
    with pytest.raises(ModelError, match='not found'):
        RobotModel.from_urdf('/no/such/robot.urdf', 'ee', None)
    with pytest.raises(ModelError, match='semi-axes'):
        LinkEllipsoid('l', 'link1', [0, 0, 0], [1, 0, 0], 0.0, 0.1)
    bad = (LinkEllipsoid('l', 'no_such_link', [0, 0, 0], [1, 0, 0], 0.5, 0.1),)
    with pytest.raises(ModelError, match='unknown frame'):
        RobotModel.from_urdf(paper_arm_urdf_path(), 'ee', bad)

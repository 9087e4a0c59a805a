"""Manipulability: value against its definition and gradient against finite differences."""

import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.measures.manipulability import manipulability
from collidability_ros.core.model.robot import RobotModel, paper_arm_urdf_path

ROBOT = RobotModel.from_urdf(paper_arm_urdf_path(), 'ee', None)


def jacobian(q):
    data = ROBOT.create_data()
    pin.computeJointJacobians(ROBOT.model, data, q)
    pin.updateFramePlacements(ROBOT.model, data)
    return pin.getFrameJacobian(ROBOT.model, data, ROBOT.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)


@pytest.mark.parametrize('seed', range(20))
def test_gradient_matches_finite_differences(seed):
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, ROBOT.nq)
    J = jacobian(q)
    result = manipulability(J[:3], J[3:])
    singular_values = np.linalg.svd(J[:3], compute_uv=False)
    assert result.value == pytest.approx(np.prod(singular_values), rel=1e-10)
    step = 1e-6
    fd = np.zeros(ROBOT.nv)
    for k in range(ROBOT.nv):
        dq = np.zeros(ROBOT.nv)
        dq[k] = step
        Jp, Jm = (
            jacobian(pin.integrate(ROBOT.model, q, dq)),
            jacobian(pin.integrate(ROBOT.model, q, -dq)),
        )
        fd[k] = (manipulability(Jp[:3], Jp[3:]).value - manipulability(Jm[:3], Jm[3:]).value) / (
            2 * step
        )
    assert np.allclose(result.gradient, fd, rtol=1e-6, atol=1e-7)


def test_stretched_arm_is_singular():
    J = jacobian(np.zeros(ROBOT.nq))
    result = manipulability(J[:3], J[3:])
    assert result.value == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.isfinite(result.gradient))

"""Tests of collidability_ros.core.laws.task: J, Jdot, Jdot v, M and N, independently."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from collidability_ros.core.exceptions import InputError, ModelError
from collidability_ros.core.laws.task import (
    TaskState,
    compute_task_state,
    orientation_error,
    pose_task,
)

PAPER_ARM = Path(__file__).parents[3] / 'collidability_ros' / 'description' / 'paper_arm.urdf'
PANDA = (
    Path(pin.__file__).parents[4]
    / 'share/example-robot-data/robots/panda_description/urdf/panda.urdf'
)
LWA = pin.LOCAL_WORLD_ALIGNED


def models():
    """(name, model, end-effector frame id): the paper arm when present, Pinocchio's sample."""
    out = []
    if PAPER_ARM.exists():
        arm = pin.buildModelFromUrdf(str(PAPER_ARM))
        out.append(('paper_arm', arm, arm.getFrameId('ee')))
    sample = pin.buildSampleModelManipulator()
    out.append(('sample', sample, sample.getFrameId('effector_body')))
    if PANDA.exists():
        panda = pin.buildModelFromUrdf(str(PANDA))
        out.append(('panda', panda, panda.getFrameId('panda_hand_tcp')))
    return out


MODELS = models()


def random_states(model, count, seed):
    """``count`` random (q, v) pairs inside the position limits, v ~ N(0, 1) [rad/s]."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        yield q, rng.normal(size=model.nv)


def frame_position_and_jacobian(model, q, frame_id):
    """Reference p_WE and J from a fresh data (independent of compute_task_state)."""
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, frame_id, LWA)[:3]
    return data.oMf[frame_id].translation.copy(), J.copy()


@pytest.mark.parametrize(('name', 'model', 'fid'), MODELS, ids=[m[0] for m in MODELS])
def test_jacobian_and_its_time_derivative_match_finite_differences(name, model, fid):
    data = model.createData()
    h = 1e-6
    for q, v in random_states(model, 20, seed=1):
        task = compute_task_state(model, data, q, v, fid)
        q_plus = pin.integrate(model, q, v * h)
        q_minus = pin.integrate(model, q, -v * h)
        p_plus, J_plus = frame_position_and_jacobian(model, q_plus, fid)
        p_minus, J_minus = frame_position_and_jacobian(model, q_minus, fid)
        np.testing.assert_allclose(task.v_WE, (p_plus - p_minus) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(task.Jdot, (J_plus - J_minus) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(task.Jdot_v, task.Jdot @ v, atol=1e-12)


@pytest.mark.parametrize(('name', 'model', 'fid'), MODELS, ids=[m[0] for m in MODELS])
def test_jdot_v_is_the_classical_acceleration_at_zero_joint_acceleration(name, model, fid):
    data, ref = model.createData(), model.createData()
    for q, v in random_states(model, 20, seed=2):
        task = compute_task_state(model, data, q, v, fid)
        pin.forwardKinematics(model, ref, q, v, np.zeros(model.nv))
        a_WE = pin.getFrameClassicalAcceleration(model, ref, fid, LWA).linear
        np.testing.assert_allclose(task.Jdot_v, a_WE, atol=1e-10)
        # And the second-order finite difference of the EE position along q(t) = q0 + v t.
        h = 1e-4
        p = [
            frame_position_and_jacobian(model, pin.integrate(model, q, v * s), fid)[0]
            for s in (-h, 0.0, h)
        ]
        np.testing.assert_allclose(task.Jdot_v, (p[0] - 2 * p[1] + p[2]) / h**2, atol=1e-5)


@pytest.mark.parametrize(('name', 'model', 'fid'), MODELS, ids=[m[0] for m in MODELS])
def test_dynamics_terms_match_crba_and_rnea(name, model, fid):
    data, ref = model.createData(), model.createData()
    for q, v in random_states(model, 10, seed=3):
        task = compute_task_state(model, data, q, v, fid)
        M = pin.crba(model, ref, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(task.M, M, atol=1e-12)
        np.testing.assert_allclose(
            task.nle, pin.rnea(model, ref, q, v, np.zeros(model.nv)), atol=1e-10
        )
        p_WE, J = frame_position_and_jacobian(model, q, fid)
        np.testing.assert_allclose(task.p_WE, p_WE, atol=1e-14)
        np.testing.assert_allclose(task.J, J, atol=1e-14)


def test_kinematics_only_state_equals_the_full_one_without_dynamics():
    name, model, fid = MODELS[0]
    data = model.createData()
    for q, v in random_states(model, 5, seed=4):
        full = compute_task_state(model, data, q, v, fid)
        kin = compute_task_state(model, data, q, v, fid, with_dynamics=False)
        assert kin.M is None and kin.nle is None and not kin.has_dynamics
        for field in ('p_WE', 'v_WE', 'J', 'Jdot', 'Jdot_v'):
            np.testing.assert_allclose(getattr(kin, field), getattr(full, field), atol=1e-14)


def test_task_state_is_a_snapshot_independent_of_the_reused_data():
    name, model, fid = MODELS[0]
    data = model.createData()
    (q1, v1), (q2, v2) = random_states(model, 2, seed=5)
    first = compute_task_state(model, data, q1, v1, fid)
    kept = {f: np.copy(getattr(first, f)) for f in ('p_WE', 'J', 'Jdot', 'M', 'nle')}
    compute_task_state(model, data, q2, v2, fid)
    for f, value in kept.items():
        np.testing.assert_array_equal(getattr(first, f), value)
    assert isinstance(first, TaskState)


def test_bad_inputs_raise_package_errors():
    name, model, fid = MODELS[0]
    data = model.createData()
    q, v = np.zeros(model.nq), np.zeros(model.nv)
    with pytest.raises(InputError):
        compute_task_state(model, data, q[:-1], v, fid)
    with pytest.raises(InputError):
        compute_task_state(model, data, q, np.full(model.nv, np.nan), fid)
    with pytest.raises(ModelError):
        compute_task_state(model, data, q, v, model.nframes)


# -- the pose task (task.orientation, issue 10) ------------------------------------------------


def _rotation(model, q, fid):
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[fid].rotation.copy()


@pytest.mark.parametrize(('name', 'model', 'fid'), MODELS, ids=[m[0] for m in MODELS])
def test_pose_task_rows_match_finite_differences_of_position_and_log_map(name, model, fid):
    h = 1e-6
    for q, v in random_states(model, 3, seed=11):
        task = pose_task(compute_task_state(model, model.createData(), q, v, fid))
        assert task.J.shape == (6, model.nv) and task.p_WE.shape == (6,)
        R = task.R_WE
        np.testing.assert_allclose(R, _rotation(model, q, fid), atol=1e-12)
        for k in range(model.nv):
            dq = np.zeros(model.nv)
            dq[k] = h
            q_plus = pin.integrate(model, q, dq)
            # orientation_error(R, R(q + dq)) = log3(R(q+dq) R^T): the world-frame rotation
            d_rot = orientation_error(R, _rotation(model, q_plus, fid)) / h
            np.testing.assert_allclose(d_rot, task.J[3:, k], atol=1e-5)
        # Jdot of the angular rows along v, against a finite difference of J_ang
        q_plus = pin.integrate(model, q, v * h)
        J_plus = pose_task(compute_task_state(model, model.createData(), q_plus, v, fid)).J
        np.testing.assert_allclose((J_plus - task.J)[3:] / h, task.Jdot[3:], atol=1e-4)
        np.testing.assert_allclose(task.v_WE, task.J @ v, atol=1e-12)


def test_orientation_error_is_the_rotation_vector_between_the_orientations():
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    R = pin.rpy.rpyToMatrix(0.3, -0.2, 1.0)
    R_d = pin.exp3(0.7 * axis) @ R
    np.testing.assert_allclose(orientation_error(R, R_d), 0.7 * axis, atol=1e-12)
    np.testing.assert_allclose(orientation_error(R, R), np.zeros(3), atol=1e-12)

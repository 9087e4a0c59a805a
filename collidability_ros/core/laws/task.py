"""End-effector position task: the kinematic and dynamic quantities the control laws consume.

The task space is the position of the end-effector frame origin E in the world frame W
(m = 3). Jacobians are Pinocchio's LOCAL_WORLD_ALIGNED frame Jacobians (origin at E, axes of
W), translational rows only, so that ``v_WE = J v`` and

    a_WE = J a + Jdot v                                          (eq. 42)

where ``a_WE`` is the classical (not spatial) acceleration of E and ``Jdot v`` is that
acceleration at zero joint acceleration.

The caller owns ``data`` (Pinocchio's model/data split): :func:`compute_task_state` runs the
kinematics into it and copies out what the laws need, so the returned :class:`TaskState` stays
valid after ``data`` is reused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from collidability_ros.core._compiled import lazy_kernels
from collidability_ros.core.exceptions import InputError, ModelError

__all__ = ['TaskState', 'compute_task_state', 'orientation_error', 'pose_task']

kernels = lazy_kernels(__package__)

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class TaskState:
    """Snapshot of the end-effector position task at one joint state (q, v).

    Attributes:
        q: Joint configuration, shape (nq,) [rad].
        v: Joint velocity θdot, shape (nv,) [rad/s].
        p_WE: Position of the end-effector origin E in W, shape (3,) [m].
        v_WE: Its velocity ``J v``, shape (3,) [m/s].
        J: Translational Jacobian of E in the axes of W, shape (3, nv) [m/rad].
        Jdot: Its time derivative along the motion, shape (3, nv) [m/(rad s)].
        Jdot_v: ``Jdot v``, the classical acceleration of E at zero joint acceleration,
            shape (3,) [m/s^2].
        M: Joint-space inertia matrix M(q), shape (nv, nv) [kg m^2]; None without dynamics.
        nle: Nonlinear effects N(q, v) (Coriolis, centrifugal and gravity), shape (nv,) [N m];
            None without dynamics.
        J_ang: Angular Jacobian of the end-effector body in the axes of W, shape (3, nv) [1]
            (its columns are the joint axes the chain Hessians need); None if not computed.
        R_WE: Orientation of the end-effector frame in W, shape (3, 3); None if not computed.
        Jdot_ang: Time derivative of ``J_ang`` along the motion, shape (3, nv); None if not
            computed.
    """

    q: np.ndarray
    v: np.ndarray
    p_WE: np.ndarray
    v_WE: np.ndarray
    J: np.ndarray
    Jdot: np.ndarray
    Jdot_v: np.ndarray
    M: np.ndarray | None = None
    nle: np.ndarray | None = None
    J_ang: np.ndarray | None = None
    R_WE: np.ndarray | None = None
    Jdot_ang: np.ndarray | None = None

    @property
    def has_dynamics(self) -> bool:
        """True when M and nle were computed."""
        return self.M is not None


def compute_task_state(
    model: pin.Model,
    data: pin.Data,
    q: np.ndarray,
    v: np.ndarray,
    ee_frame_id: int,
    with_dynamics: bool = True,
) -> TaskState:
    """Compute the end-effector task quantities at (q, v) into the caller's ``data``.

    One Pinocchio pass: ``computeAllTerms`` with dynamics (kinematics, Jacobians and their time
    variation, M, N), ``computeJointJacobiansTimeVariation`` without; then the single frame
    ``ee_frame_id`` is placed.

    Args:
        model: Robot model (never modified).
        data: Workspace owned by the caller; overwritten.
        q: Joint configuration, shape (nq,) [rad].
        v: Joint velocity, shape (nv,) [rad/s].
        ee_frame_id: Index of the end-effector frame in ``model.frames``.
        with_dynamics: Also compute M(q) and N(q, v) (needed by the dynamic law).

    Raises:
        InputError: q or v has the wrong shape or is not finite.
        ModelError: ee_frame_id is not a frame of the model.
    """
    q, v = _checked_state(model, q, v)
    if not 0 <= ee_frame_id < model.nframes:
        raise ModelError(f'frame id {ee_frame_id} out of range', name=str(ee_frame_id))
    if with_dynamics:
        pin.computeAllTerms(model, data, q, v)
    else:
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
    oMf = pin.updateFramePlacement(model, data, ee_frame_id)
    # Both come back as fresh C-ordered arrays: their row blocks are used as views, not copied.
    J6 = pin.getFrameJacobian(model, data, ee_frame_id, _LWA)
    J = J6[:3]
    Jdot6 = pin.getFrameJacobianTimeVariation(model, data, ee_frame_id, _LWA)
    Jdot = Jdot6[:3]
    return TaskState(
        q=q,
        v=v,
        p_WE=oMf.translation.copy(),
        v_WE=J @ v,
        J=J,
        Jdot=Jdot,
        Jdot_v=Jdot @ v,
        M=data.M.copy() if with_dynamics else None,
        nle=data.nle.copy() if with_dynamics else None,
        J_ang=J6[3:],
        R_WE=oMf.rotation.copy(),
        Jdot_ang=Jdot6[3:],
    )


def orientation_error(R_WE: np.ndarray, R_WE_d: np.ndarray) -> np.ndarray:
    """Rotation vector [rad] in W that turns ``R_WE`` into ``R_WE_d``: ``log3(R_d R^T)``.

    Its derivative along the motion is ``-omega_WE`` to first order (``omega = J_ang v``), so a
    pose task takes it as the orientation part of the error ``x_d - x``.
    """
    return np.asarray(pin.log3(np.asarray(R_WE_d) @ np.asarray(R_WE).T))


def pose_task(task: TaskState) -> TaskState:
    """The 6-D pose task of a position task state: rows ``[J; J_ang]`` (W axes).

    ``p_WE`` becomes ``[p_WE, 0, 0, 0]``: with the desired vector ``[p_d, orientation_error(R_WE,
    R_d)]`` the laws' error ``x_d - x`` is ``[p_d - p, log3(R_d R^T)]``; velocities
    ``[v_WE, omega]``, ``Jdot_v`` the classical acceleration (linear and angular).

    Raises:
        ModelError: the state was computed without the angular quantities.
    """
    if task.J_ang is None or task.R_WE is None or task.Jdot_ang is None:
        raise ModelError('pose task needs J_ang, R_WE and Jdot_ang', name='task.orientation')
    J = np.vstack([task.J, task.J_ang])
    Jdot = np.vstack([task.Jdot, task.Jdot_ang])
    return TaskState(
        q=task.q,
        v=task.v,
        p_WE=np.concatenate([task.p_WE, np.zeros(3)]),
        v_WE=J @ task.v,
        J=J,
        Jdot=Jdot,
        Jdot_v=Jdot @ task.v,
        M=task.M,
        nle=task.nle,
        J_ang=task.J_ang,
        R_WE=task.R_WE,
        Jdot_ang=task.Jdot_ang,
    )


def _checked_state(model: pin.Model, q: np.ndarray, v: np.ndarray):
    """Copies of q and v as float arrays of the model's sizes, finite."""
    q = np.array(q, dtype=float)
    v = np.array(v, dtype=float)
    all_finite = kernels().all_finite  # np.isfinite(x).all() costs ~2 µs on 7 values
    if q.shape != (model.nq,) or not all_finite(q):
        raise InputError('q', q, f'expected {model.nq} finite values')
    if v.shape != (model.nv,) or not all_finite(v):
        raise InputError('v', v, f'expected {model.nv} finite values')
    return q, v

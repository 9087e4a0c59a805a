"""Torque-bounded dynamic redundancy resolution (eq. 53, 55, 62, 63).

With e = x_d - x_e, edot = xdot_d - J θdot and P = I - J^+ J:

    a       = xddot_d + K_v edot + K_p e - Jdot θdot                   (task acceleration)
    τ_R     = M J^+ a + N                                               (eq. 62)
    θdot_R  = J^+ J θdot            (θ_R of eq. 46/51/55, reading notes)
    edot_N  = P g - P θdot                                              (eq. 54)
    φ_N     = P {gdot + (J^+ Jdot)^T (θdot_R - g) + K_N edot_N}         (eq. 55)
    τ_N     = M φ_N                                                     (eq. 62)
    τ       = Sat(τ_R, τ_N)      (eq. 63, with task scaling; N is not scaled)

so that ``|τ_i| <= τ_max_i`` (eq. 61). Away from singularities and without saturation the task
error obeys ``eddot + K_v edot + K_p e = 0`` and ``|edot_N|`` decays as ``exp(-K_N t)``
(Proposition 3, scalar K_N). Both need ``J J^+ = I``: where the pseudoinverse is damped
(σ_min < ε, see :mod:`~collidability_ros.core.laws.pseudoinverse`) the task is under-realised along
the weak direction and P leaks into it, so neither statement holds exactly there.

Torque saturation and self-motion speed: the bias N(q, v) is never scaled. A large g makes the
self-motion fast, its Coriolis and centrifugal torques grow, and N(q, v) alone can exceed the
bound (``infeasible``): the law then outputs N clipped and cannot track. Keep g bounded
(measured on the paper arm: 8 rad/s saturates k but keeps the task; 12 rad/s does not).

Joint position and velocity limits (issue 8), with acceleration bounds
``a_lo <= θddot <= a_hi`` from :func:`.limits.acceleration_bounds`. The torque maps to the
joint acceleration through the coupled ``θddot = M^-1 (τ - N)``, so the bounds are imposed on
the stacked rows ``[τ; M^-1 (τ - N)]`` of the command, which is affine in the task scale s and
the null scale k; no inverse of M is needed, since ``M^-1 (τ_R - N) = J^+ a`` and
``M^-1 τ_N = φ_N``:

    rows       [τ; θddot] = β + s ([τ_R; J^+ a] - β) + k [τ_N; φ_N]
    base       β = [N + M a_b; a_b],   a_b = clip(0, a_lo, a_hi)   (brake only when needed)
    bounds     [-τ_max; a_lo] <= rows <= [τ_max; a_hi]

with the same two-step Sat (:func:`.saturation.saturate_bounds`), the torque being the first n
rows. Inside the limits and within the velocity bound ``a_b = 0`` and β is ``[N; 0]``: when the
acceleration rows do not bind the result is the paper's Sat bit for bit. When the joint must
brake (its velocity exceeds the braking profile) the base brakes it, and the task is scaled
towards that braking motion.

Closed-loop guarantee: if the model is the plant's (same M, N, no unmodelled joint damping),
the plant integrates ``v' = v + θddot dt, q' = q + v' dt`` at the control period, and no step
is ``infeasible`` (the braking base ``N + M a_b`` is within the torque bounds), then every
joint stays within its position limits and its velocity limit at every control sample
(:mod:`.limits`). ``infeasible`` happens when the braking deceleration parameter asks more than
the torques give (the needed deceleration is at most ``(1 + sqrt 5) b``, see :mod:`.limits`)
or gravity alone exceeds the torque bound; the command is then the base clipped to the torque
bound.

SNS (``saturation: 'sns'``, :mod:`.sns`) works on the acceleration rows: when the task's joint
acceleration ``J^+ a`` breaks an acceleration bound, the most critical joints are held at
their bound and the task acceleration is solved with the others around the braking base,
``θddot = a_b + q̈_sat + (J W)^+ (s_SNS (a - J a_b) - J q̈_sat)``; the null-space term moves only
the free joints. The stacked Sat above then enforces the torque rows (and scales that command
towards the base if needed), so the reported task scale is ``s_SNS`` times the Sat's. The torque
bounds themselves are not handled by SNS (they couple all joints through M).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from collidability_ros.core._checks import (
    joint_vector,
    positive_vector,
    set_positive_field,
    set_pseudoinverse_fields,
    task_vector,
)
from collidability_ros.core._compiled import call_kernel, lazy_kernels
from collidability_ros.core.exceptions import ConfigError, InputError
from collidability_ros.core.laws.pseudoinverse import (
    DEFAULT_MAX_DAMPING,
    DEFAULT_SINGULAR_VALUE_THRESHOLD,
    DampedPseudoinverse,
    pseudoinverse_for,
)
from collidability_ros.core.laws.saturation import (
    SaturationResult,
    joints_on_bound,
    raise_on_status,
    saturate,
)
from collidability_ros.core.laws.task import TaskState

__all__ = [
    'DynamicLawConfig',
    'DynamicCommand',
    'SafeTorque',
    'dynamic_step',
    'gravity_compensation_with_damping',
]

kernels = lazy_kernels(__package__)


@dataclass(frozen=True)
class DynamicLawConfig:
    """Parameters of the torque-bounded dynamic law.

    Attributes:
        position_gain_per_s2: K_p [1/s^2] > 0 on the position error e.
        velocity_gain_per_s: K_v [1/s] > 0 on the velocity error edot.
        nullspace_gain_per_s: K_N [1/s] > 0 on the null-space velocity error edot_N.
        torque_limit_nm: τ_max, one bound [N m] > 0 per joint (stored as a tuple).
        singular_value_threshold: ε [m/rad] > 0 of the damped pseudoinverse.
        max_damping: λ_max [m/rad] >= 0 of the damped pseudoinverse.
        saturation: ``'scale'`` (task scaling, the paper's) or ``'sns'`` (saturation in the
            null space of the acceleration rows first; used with acceleration bounds only).
    """

    position_gain_per_s2: float
    velocity_gain_per_s: float
    nullspace_gain_per_s: float
    torque_limit_nm: tuple[float, ...]
    singular_value_threshold: float = DEFAULT_SINGULAR_VALUE_THRESHOLD
    max_damping: float = DEFAULT_MAX_DAMPING
    saturation: str = 'scale'
    _torque_limit: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        """Validate, and keep the limits as a tuple (hashable) and an array (hot path)."""
        limits = positive_vector('torque_limit_nm', self.torque_limit_nm, '[N m]')
        object.__setattr__(self, 'torque_limit_nm', tuple(limits.tolist()))
        object.__setattr__(self, '_torque_limit', limits)
        set_positive_field(self, 'position_gain_per_s2', '[1/s^2]')
        set_positive_field(self, 'velocity_gain_per_s', '[1/s]')
        set_positive_field(self, 'nullspace_gain_per_s', '[1/s]')
        set_pseudoinverse_fields(self)
        if self.saturation not in ('scale', 'sns'):
            raise ConfigError('saturation', self.saturation, 'scale or sns')

    @property
    def torque_limit(self) -> np.ndarray:
        """τ_max as a read-only array, shape (n,) [N m]."""
        return self._torque_limit


@dataclass(frozen=True)
class DynamicCommand:
    """Output of one step of the dynamic law.

    Attributes:
        tau: Bounded joint torque command τ, shape (n,) [N m].
        tau_R: Range-space torque M J^+ a + N before scaling, shape (n,) [N m].
        tau_N: Null-space torque M φ_N before Sat, shape (n,) [N m].
        tau_N_applied: The part of it applied, ``null_scale * tau_N`` [N m].
        task_scale: s in [0, 1]; < 1 when τ_R alone violated a bound (M J^+ a scaled, N not).
        null_scale: k in [0, 1] of eq. 63.
        infeasible: True when N(q, v) alone violates a bound (τ is N clipped).
        saturated: True when s < 1, k < 1 or infeasible.
        tracking_error: e = x_d - x_e, shape (3,) [m].
        tracking_error_rate: edot = xdot_d - J θdot, shape (3,) [m/s].
        task_acceleration: a = xddot_d + K_v edot + K_p e - Jdot θdot, shape (3,) [m/s^2].
        edot_N: Null-space velocity error (I - J^+ J)(g - θdot), shape (n,) [rad/s].
        qdot_N: Null-space (self-motion) velocity θdot_N = (I - J^+ J) θdot of the measured
            state (eq. 54), shape (n,) [rad/s].
        damping: λ of the pseudoinverse [m/rad] (0: exact).
        sigma_min: Smallest singular value of J [m/rad].
        saturated_joints: Joints whose torque or acceleration sits on a bound (increasing).
        sns_joints: Joints SNS held at an acceleration bound, removed from the task.
    """

    tau: np.ndarray
    tau_R: np.ndarray
    tau_N: np.ndarray
    tau_N_applied: np.ndarray
    task_scale: float
    null_scale: float
    infeasible: bool
    saturated: bool
    tracking_error: np.ndarray
    tracking_error_rate: np.ndarray
    task_acceleration: np.ndarray
    edot_N: np.ndarray
    qdot_N: np.ndarray
    damping: float
    sigma_min: float
    saturated_joints: tuple[int, ...] = ()
    sns_joints: tuple[int, ...] = ()

    @property
    def edot_N_norm(self) -> float:
        """|edot_N| [rad/s], the Lyapunov-function argument of eq. 58."""
        return float(np.linalg.norm(self.edot_N))


def dynamic_step(
    cfg: DynamicLawConfig,
    task: TaskState,
    x_d: np.ndarray,
    xdot_d: np.ndarray,
    xddot_d: np.ndarray,
    g: np.ndarray,
    gdot: np.ndarray,
    pinv: DampedPseudoinverse | None = None,
    accel_bounds: tuple[np.ndarray, np.ndarray] | None = None,
) -> DynamicCommand:
    """One step of the torque-bounded dynamic law.

    Args:
        cfg: Gains and bounds.
        task: Task state at the current (q, v), computed with dynamics (M and N).
        x_d: Desired end-effector position in W, shape (3,) [m].
        xdot_d: Desired end-effector velocity, shape (3,) [m/s].
        xddot_d: Desired end-effector acceleration, shape (3,) [m/s^2].
        g: Desired null-space joint velocity g (e.g. α ∇C), shape (n,) [rad/s].
        gdot: Its time derivative along the motion, shape (n,) [rad/s^2].
        pinv: J^+ of ``task.J`` if the caller already has it (computed with the parameters of
            ``cfg``); computed here when None.
        accel_bounds: ``(a_lo, a_hi)`` joint acceleration bounds [rad/s^2], shape (n,) each,
            ``a_lo <= a_hi`` (:func:`.limits.acceleration_bounds`); None: torque bounds only.

    Raises:
        ConfigError: the number of torque limits is not the number of joints.
        InputError: an input has the wrong shape or the task state lacks dynamics.
        NumericalError: a non-finite value reached the saturation.
    """
    n = task.J.shape[1]
    bound = cfg.torque_limit
    if bound.shape != (n,):
        raise ConfigError('torque_limit_nm', cfg.torque_limit_nm, f'{n} values')
    if not task.has_dynamics:
        raise InputError('task', 'TaskState without M, nle', 'use with_dynamics=True')
    m = task.J.shape[0]  # 3 (position task) or 6 (pose task, :func:`.task.pose_task`)
    x_d, xdot_d = task_vector('x_d', x_d, m), task_vector('xdot_d', xdot_d, m)
    xddot_d = task_vector('xddot_d', xddot_d, m)
    g, gdot = joint_vector('g', g, n), joint_vector('gdot', gdot, n)

    pinv = pseudoinverse_for(task.J, pinv, cfg.singular_value_threshold, cfg.max_damping)
    # Everything before Sat in one compiled call (:func:`._kernels.dynamic_parts`); the
    # coupling (J^+ Jdot)^T (θdot_R - g) as Jdot^T ((J^+)^T (θdot_R - g)): no n x n product.
    e, edot, a = np.empty(m), np.empty(m), np.empty(m)
    qddot_R, tau_R, qdot_R, qdot_N = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    edot_N, inner, phi_N, tau_N = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    arrays = (pinv.J_pinv, pinv.null_projector, task.M, task.nle, task.Jdot, task.Jdot_v)
    arrays += (task.v_WE, task.v, task.p_WE, x_d, xdot_d, xddot_d, g, gdot)
    gains = (cfg.position_gain_per_s2, cfg.velocity_gain_per_s, cfg.nullspace_gain_per_s)
    outputs = (e, edot, a, qddot_R, tau_R, qdot_R, qdot_N, edot_N, inner, phi_N, tau_N)
    call_kernel(kernels().dynamic_parts, arrays, *gains, *outputs)
    sns_joints: tuple[int, ...] = ()
    sns_scale = 1.0

    if accel_bounds is None:
        sat = saturate(tau_R, tau_N, bound, bias=task.nle)
        tau = sat.command
        at_bound = joints_on_bound(tau, -bound, bound)
    else:
        a_lo = joint_vector('accel_bounds[0]', accel_bounds[0], n)
        a_hi = joint_vector('accel_bounds[1]', accel_bounds[1], n)
        # SNS on the accelerations when the task alone breaks a bound, the Sat of the stacked
        # rows [τ; θddot] and the joints on a bound (rtol 1e-9), in one compiled call.
        K = kernels()
        rows, rows_z = np.empty(2 * n), np.empty(2 * n)
        lower, upper = np.empty(2 * n), np.empty(2 * n)
        joints, order = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
        arrays = (task.J, pinv.J_pinv, pinv.null_projector, task.M, task.nle, a, inner)
        arrays += (qddot_R, tau_R, phi_N, tau_N, bound, a_lo, a_hi)
        scalars = (cfg.saturation == 'sns', pinv.sigma_min, cfg.singular_value_threshold)
        scalars += (cfg.max_damping, 1e-9)
        outputs = (rows, rows_z, lower, upper, joints, order)
        s, k, status, sns_status, sns_count, count, sns_scale = call_kernel(
            K.dynamic_bounded_step, arrays, *scalars, *outputs
        )
        limits = (cfg.singular_value_threshold, cfg.max_damping)
        raise_on_status(status, sns_status, *limits, (lower, upper), rows)
        if status == K.SATURATION_INFEASIBLE:
            sat = SaturationResult(rows, 0.0, 0.0, True, True)
        else:
            sat = SaturationResult(rows, s, k, False, s < 1.0 or k < 1.0)
        if sns_status == K.SNS_OK:
            sns_joints = tuple(order[:sns_count].tolist())
        tau, tau_null = rows[:n], rows_z[:n]
        at_bound = joints[:count]
    return DynamicCommand(
        tau=tau,
        tau_R=tau_R,
        tau_N=tau_N,
        tau_N_applied=sat.null_scale * (tau_N if accel_bounds is None else tau_null),
        task_scale=sns_scale * sat.task_scale,
        null_scale=sat.null_scale,
        infeasible=sat.infeasible,
        saturated=sat.saturated or sns_scale < 1.0,
        tracking_error=e,
        tracking_error_rate=edot,
        task_acceleration=a,
        edot_N=edot_N,
        qdot_N=qdot_N,
        damping=pinv.damping,
        sigma_min=pinv.sigma_min,
        saturated_joints=tuple(at_bound.tolist()),
        sns_joints=sns_joints,
    )


@dataclass(frozen=True)
class SafeTorque:
    """A safe torque command and whether it had to be clipped.

    Attributes:
        tau: ``G(q) - D θdot`` clipped to the torque bound, shape (n,) [N m].
        clipped: True when a component hit the bound (gravity cannot be held there).
    """

    tau: np.ndarray
    clipped: bool


def gravity_compensation_with_damping(
    model: pin.Model,
    data: pin.Data,
    q: np.ndarray,
    v: np.ndarray,
    damping_nm_s_per_rad,
    torque_limit,
) -> SafeTorque:
    """Safe fallback torque: hold against gravity and brake, ``τ = G(q) - D θdot``, clipped.

    Args:
        model: Robot model (its ``gravity`` is the one compensated).
        data: Workspace owned by the caller; overwritten.
        q: Joint configuration, shape (nq,) [rad].
        v: Joint velocity, shape (nv,) [rad/s].
        damping_nm_s_per_rad: D, scalar or shape (nv,), >= 0 [N m s/rad].
        torque_limit: Bounds τ_max, scalar or shape (nv,), > 0 [N m].
    """
    v = joint_vector('v', v, model.nv)
    damping = np.broadcast_to(np.asarray(damping_nm_s_per_rad, dtype=float), (model.nv,))
    limit = np.broadcast_to(np.asarray(torque_limit, dtype=float), (model.nv,))
    if not (np.isfinite(damping).all() and (damping >= 0.0).all()):
        raise InputError('damping_nm_s_per_rad', damping_nm_s_per_rad, 'finite values >= 0')
    if not (limit > 0.0).all():
        raise InputError('torque_limit', torque_limit, 'values > 0')
    tau = pin.computeGeneralizedGravity(model, data, np.asarray(q, dtype=float)) - damping * v
    clipped_tau = np.clip(tau, -limit, limit)
    return SafeTorque(clipped_tau, bool(np.any(clipped_tau != tau)))

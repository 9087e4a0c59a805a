"""Velocity-bounded kinematic redundancy resolution (eq. 3, 40, 41).

With task-space feedback on the end-effector position error e = x_d - x_e:

    xdot_cmd = xdot_d + K_p e
    θdot_R   = J^+ xdot_cmd                     (range space)
    θdot_N   = (I - J^+ J) g                    (null space; g = α ∇C, or any subtask)
    θdot     = Sat(θdot_R, θdot_N)              (eq. 41, with task scaling, see saturation)

so that ``|θdot_i| <= θdot_max_i`` (eq. 40). Away from singularities and without saturation
the closed loop is ``edot = -K_p e``.

Joint position limits (issue 8): given per-joint bounds ``lower <= θdot <= upper`` (from
:func:`.limits.velocity_bounds`, asymmetric near a limit) the same Sat runs with them
(:func:`.saturation.saturate_bounds`): one control period of the command never crosses a
position limit. ``saturation`` chooses what happens when the range-space part alone breaks a
bound: ``'scale'`` scales the task (the paper's behaviour), ``'sns'`` first saturates joints
in the null space (:mod:`.sns`) and scales only if that is not enough. Without bounds, or with
``lower = -θdot_max, upper = θdot_max``, the result is the paper's Sat bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from collidability_ros.core._checks import (
    joint_vector,
    positive_vector,
    set_positive_field,
    set_pseudoinverse_fields,
    task_vector,
)
from collidability_ros.core._compiled import call_kernel, lazy_kernels
from collidability_ros.core.exceptions import ConfigError, InputError, NumericalError
from collidability_ros.core.laws.pseudoinverse import (
    DEFAULT_MAX_DAMPING,
    DEFAULT_SINGULAR_VALUE_THRESHOLD,
    DampedPseudoinverse,
    pseudoinverse_for,
)
from collidability_ros.core.laws.saturation import ON_BOUND_RTOL, raise_on_status
from collidability_ros.core.laws.task import TaskState

__all__ = ['SATURATION_MODES', 'KinematicLawConfig', 'KinematicCommand', 'kinematic_step']

kernels = lazy_kernels(__package__)

SATURATION_MODES = ('scale', 'sns')
"""``saturation``: what to do when the range-space part alone breaks a bound."""


@dataclass(frozen=True)
class KinematicLawConfig:
    """Parameters of the velocity-bounded kinematic law.

    Attributes:
        position_gain_per_s: K_p [1/s] > 0, scalar gain on the position error.
        velocity_limit_rad_s: θdot_max, one bound [rad/s] > 0 per joint (stored as a tuple).
        singular_value_threshold: ε [m/rad] > 0 of the damped pseudoinverse.
        max_damping: λ_max [m/rad] >= 0 of the damped pseudoinverse.
        saturation: ``'scale'`` (task scaling, the paper's) or ``'sns'`` (saturation in the
            null space first, :mod:`.sns`).
    """

    position_gain_per_s: float
    velocity_limit_rad_s: tuple[float, ...]
    singular_value_threshold: float = DEFAULT_SINGULAR_VALUE_THRESHOLD
    max_damping: float = DEFAULT_MAX_DAMPING
    saturation: str = 'scale'
    _velocity_limit: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        """Validate, and keep the limits as a tuple (hashable) and an array (hot path)."""
        limits = positive_vector('velocity_limit_rad_s', self.velocity_limit_rad_s, '[rad/s]')
        object.__setattr__(self, 'velocity_limit_rad_s', tuple(limits.tolist()))
        object.__setattr__(self, '_velocity_limit', limits)
        set_positive_field(self, 'position_gain_per_s', '[1/s]')
        set_pseudoinverse_fields(self)
        if self.saturation not in SATURATION_MODES:
            raise ConfigError('saturation', self.saturation, ' or '.join(SATURATION_MODES))

    @property
    def velocity_limit(self) -> np.ndarray:
        """θdot_max as a read-only array, shape (n,) [rad/s]."""
        return self._velocity_limit


@dataclass(frozen=True)
class KinematicCommand:
    """Output of one step of the kinematic law.

    Attributes:
        qdot: Bounded joint velocity command θdot, shape (n,) [rad/s].
        qdot_R: Range-space part J^+ xdot_cmd before scaling, shape (n,) [rad/s].
        qdot_N: Null-space part (I - J^+ J) g before Sat, shape (n,) [rad/s].
        qdot_N_applied: The part of it applied, ``null_scale * qdot_N`` [rad/s].
        task_scale: s in [0, 1]; < 1 when θdot_R alone violated a bound.
        null_scale: k in [0, 1] of eq. 41.
        saturated: True when s < 1 or k < 1.
        tracking_error: e = x_d - x_e, shape (3,) [m].
        xdot_cmd: Task velocity command xdot_d + K_p e, shape (3,) [m/s].
        damping: λ of the pseudoinverse [m/rad] (0: exact).
        sigma_min: Smallest singular value of J [m/rad].
        infeasible: 0 was outside the bounds (a joint beyond its position limit): the command
            is the smallest motion back, the task is not executed.
        saturated_joints: Joints whose command sits on a bound (indices, increasing).
        sns_joints: Joints SNS removed from the task and held at a bound (in that order).
    """

    qdot: np.ndarray
    qdot_R: np.ndarray
    qdot_N: np.ndarray
    qdot_N_applied: np.ndarray
    task_scale: float
    null_scale: float
    saturated: bool
    tracking_error: np.ndarray
    xdot_cmd: np.ndarray
    damping: float
    sigma_min: float
    infeasible: bool = False
    saturated_joints: tuple[int, ...] = ()
    sns_joints: tuple[int, ...] = ()


def kinematic_step(
    cfg: KinematicLawConfig,
    task: TaskState,
    x_d: np.ndarray,
    xdot_d: np.ndarray,
    g: np.ndarray,
    pinv: DampedPseudoinverse | None = None,
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
) -> KinematicCommand:
    """One step of the velocity-bounded kinematic law.

    Args:
        cfg: Gains and bounds.
        task: End-effector task state at the current (q, v) (dynamics not needed).
        x_d: Desired end-effector position in W, shape (3,) [m].
        xdot_d: Desired end-effector velocity in W, shape (3,) [m/s].
        g: Null-space vector g (e.g. α ∇C), shape (n,) [rad/s].
        pinv: J^+ of ``task.J`` if the caller already has it (computed with the parameters of
            ``cfg``); computed here when None.
        bounds: ``(lower, upper)`` joint velocity bounds [rad/s], shape (n,) each, within
            ``[-θdot_max, θdot_max]`` (:func:`.limits.velocity_bounds`); None for
            ``[-θdot_max, θdot_max]`` (the paper's symmetric Sat).

    Raises:
        ConfigError: the number of velocity limits is not the number of joints.
        InputError: an input has the wrong shape.
        NumericalError: a non-finite value reached the saturation.
    """
    n = task.J.shape[1]
    bound = cfg.velocity_limit
    if bound.shape != (n,):
        raise ConfigError('velocity_limit_rad_s', cfg.velocity_limit_rad_s, f'{n} values')
    m = task.J.shape[0]  # 3 (position task) or 6 (pose task, :func:`.task.pose_task`)
    x_d, xdot_d = task_vector('x_d', x_d, m), task_vector('xdot_d', xdot_d, m)
    g = joint_vector('g', g, n)
    pinv = pseudoinverse_for(task.J, pinv, cfg.singular_value_threshold, cfg.max_damping)
    if bounds is None and cfg.saturation == 'scale':
        return _symmetric_step(cfg, task, x_d, xdot_d, g, pinv)
    lower, upper = (-bound, bound) if bounds is None else bounds
    lower = joint_vector('bounds[0]', lower, n)
    upper = joint_vector('bounds[1]', upper, n)
    # One compiled call from the error to the bounded command; its parts are the symmetric
    # path's arithmetic (bit for bit the paper's Sat with bounds of +-θdot_max).
    K = kernels()
    e, xdot_cmd, qdot_R, qdot_N = np.empty(m), np.empty(m), np.empty(n), np.empty(n)
    qdot, qdot_task, qdot_null = np.empty(n), np.empty(n), np.empty(n)
    order, at_bound = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    arrays = (task.J, pinv.J_pinv, pinv.null_projector, x_d, xdot_d, task.p_WE)
    scalars = (cfg.position_gain_per_s, g, lower, upper, cfg.saturation == 'sns', pinv.sigma_min)
    scalars += (cfg.singular_value_threshold, cfg.max_damping, ON_BOUND_RTOL)
    outputs = (e, xdot_cmd, qdot_R, qdot_N, qdot, qdot_task, qdot_null, order, at_bound)
    task_scale, null_scale, status, sns_status, sns_count, on_count = call_kernel(
        K.kinematic_bounded_step, arrays, *scalars, *outputs
    )
    limits = (cfg.singular_value_threshold, cfg.max_damping)
    raise_on_status(status, sns_status, *limits, (lower, upper), qdot)
    infeasible = status == K.SATURATION_INFEASIBLE
    sns_joints: tuple[int, ...] = ()
    if sns_status == K.SNS_OK:  # SNS held joints at bounds; its null term is on the others
        qdot_N, sns_joints = qdot_null, tuple(order[:sns_count].tolist())
    applied = null_scale * qdot_N
    at_bound = at_bound[:on_count]
    return KinematicCommand(
        qdot=qdot,
        qdot_R=qdot_R,
        qdot_N=qdot_N,
        qdot_N_applied=applied,
        task_scale=task_scale,
        null_scale=null_scale,
        saturated=infeasible or task_scale < 1.0 or null_scale < 1.0,
        tracking_error=e,
        xdot_cmd=xdot_cmd,
        damping=pinv.damping,
        sigma_min=pinv.sigma_min,
        infeasible=infeasible,
        saturated_joints=tuple(at_bound.tolist()),
        sns_joints=sns_joints,
    )


def _symmetric_step(cfg, task, x_d, xdot_d, g, pinv) -> KinematicCommand:
    """The paper's Sat with ``[-θdot_max, θdot_max]``: one compiled call for the whole tail."""
    bound = cfg.velocity_limit
    n, m = bound.shape[0], x_d.shape[0]
    e, xdot_cmd = np.empty(m), np.empty(m)
    qdot_R, qdot_N, applied, qdot = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    at_bound = np.empty(n, dtype=np.int64)
    arrays = (pinv.J_pinv, pinv.null_projector, x_d, xdot_d, task.p_WE)
    outputs = (e, xdot_cmd, qdot_R, qdot_N, applied, qdot, at_bound)
    gain, rtol = cfg.position_gain_per_s, ON_BOUND_RTOL
    s, k, status, count = call_kernel(
        kernels().kinematic_scale_step, arrays, gain, g, bound, rtol, *outputs
    )
    if status == kernels().SATURATION_BAD_BOUND:
        raise InputError('bound', bound, 'every bound must be > 0')
    if status != kernels().SATURATION_OK:
        raise NumericalError(f'non-finite saturated command {qdot}')
    return KinematicCommand(
        qdot=qdot,
        qdot_R=qdot_R,
        qdot_N=qdot_N,
        qdot_N_applied=applied,
        task_scale=s,
        null_scale=k,
        saturated=s < 1.0 or k < 1.0,
        tracking_error=e,
        xdot_cmd=xdot_cmd,
        damping=pinv.damping,
        sigma_min=pinv.sigma_min,
        saturated_joints=tuple(at_bound[:count].tolist()),
    )
